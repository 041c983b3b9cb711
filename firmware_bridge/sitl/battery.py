"""A simple battery driven by the rotors' electrical power (docs/mavlink.md, "Battery").

Shaft power of a rotor is its reaction torque times its speed, torque = moment constant x
thrust (controllers.params: the same 0.016 m in both media), so P_shaft = c_m * |T * w|. In air
a hovering rotor turns about 744 rad/s at 4.7 N (about 56 W); in water the same thrust needs a
rotor about 29 times slower, so flight under water costs far less, as it does on real hybrids.
Electrical power = shaft power / motor+ESC efficiency + the avionics. The pack is a 4S LiPo
with a linear open-circuit voltage from 16.8 V (full) to 13.2 V (empty) and an internal
resistance; the current is P / V.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BatteryModel:
    cells: int = 4
    capacity_mah: float = 5200.0
    cell_full_v: float = 4.2
    cell_empty_v: float = 3.3
    internal_resistance_ohm: float = 0.015
    efficiency: float = 0.7  # motor + ESC, shaft power / electrical power
    avionics_w: float = 5.0

    def __post_init__(self) -> None:
        if not (self.cells >= 1 and self.capacity_mah > 0 and 0 < self.efficiency <= 1
                and self.cell_empty_v < self.cell_full_v):
            raise ValueError(f"BatteryModel: inconsistent values {self}")


def rotor_shaft_power_w(thrust_n, speed_radps, moment_constant_m: float) -> float:
    """Sum over the rotors of c_m * |thrust * speed| (W)."""
    return float(np.sum(np.abs(moment_constant_m * np.asarray(thrust_n, float) * np.asarray(speed_radps, float))))


class Battery:
    def __init__(self, model: BatteryModel | None = None):
        self.model = model if model is not None else BatteryModel()
        self.consumed_mah = 0.0
        self.energy_j = 0.0
        self.power_w = 0.0
        self.current_a = 0.0
        self.voltage_v = self.open_circuit_v()

    @property
    def remaining(self) -> float:
        """State of charge, 0..1."""
        return max(0.0, 1.0 - self.consumed_mah / self.model.capacity_mah)

    def open_circuit_v(self) -> float:
        m = self.model
        return m.cells * (m.cell_empty_v + (m.cell_full_v - m.cell_empty_v) * self.remaining)

    def step(self, shaft_power_w: float, dt_s: float) -> None:
        m = self.model
        self.power_w = shaft_power_w / m.efficiency + m.avionics_w
        ocv = self.open_circuit_v()
        # P = V I with V = ocv - R I: the smaller root of R I^2 - ocv I + P = 0
        disc = max(ocv * ocv - 4.0 * m.internal_resistance_ohm * self.power_w, 0.0)
        self.current_a = (ocv - disc**0.5) / (2.0 * m.internal_resistance_ohm)
        self.voltage_v = ocv - m.internal_resistance_ohm * self.current_a
        self.consumed_mah += self.current_a * dt_s / 3.6
        self.energy_j += self.power_w * dt_s
