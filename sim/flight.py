"""Scripted flights for tests and demos: step the sim through a schedule of velocity/yaw
setpoints (through the real geometric controller) or of direct rotor commands, and log the
ground truth. Frames: world z up, as everywhere in sim."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from controllers.types import VelocitySetpoint
from sim.simulator import Simulator


@dataclass(frozen=True)
class Leg:
    """Hold one setpoint for duration_s."""

    duration_s: float
    velocity_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0


@dataclass
class FlightLog:
    t_s: np.ndarray
    position_m: np.ndarray
    velocity_mps: np.ndarray
    tilt_deg: np.ndarray
    submerged_fraction: np.ndarray
    contact: np.ndarray


def fly_legs(sim: Simulator, legs: Sequence[Leg], log_dt_s: float = 0.02, controller=None) -> FlightLog:
    """Fly the legs with the geometric controller (a new one unless given), logging every log_dt_s."""
    from controllers.geometric import GeometricController

    ctrl = controller or GeometricController(sim.p)
    rows = []
    for leg in legs:
        sp = VelocitySetpoint(velocity_mps=np.asarray(leg.velocity_mps, float), yaw_rad=leg.yaw_rad)

        def hook(state, t, sp=sp):
            cmd, _status = ctrl.update(state, sp, sim.dt_ctrl_s)
            return cmd

        sim.set_controller(hook)
        for _ in range(int(round(leg.duration_s / log_dt_s))):
            sim.contact_seen = False
            sim.step(log_dt_s)
            R = sim.rotation()
            rows.append(
                (sim.time_s, *sim.d.qpos[0:3], *sim.d.qvel[0:3], np.degrees(np.arccos(np.clip(R[2, 2], -1, 1))),
                 sim.submerged_fraction, float(sim.contact_seen))
            )
    sim.set_controller(None)
    a = np.array(rows)
    return FlightLog(a[:, 0], a[:, 1:4], a[:, 4:7], a[:, 7], a[:, 8], a[:, 9].astype(bool))


def fly_rotors(sim: Simulator, rotor_speed_radps, duration_s: float) -> None:
    """Direct rotor commands (rad/s) for duration_s, no controller."""
    sim.set_controller(None)
    sim.set_rotor_command(rotor_speed_radps)
    sim.step(duration_s)
