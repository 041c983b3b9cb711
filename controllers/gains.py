"""Controller parameters in PX4's style: every field carries its unit, default, min and max, and
construction validates them (a ValueError names the field and the reason).

The air set starts from the authors' RotorS Lee-controller gains (docs/design.md): position (4, 4, 6),
velocity 4.7, attitude (2, 2.3, 0.15), angular rate (0.4, 0.52, 0.18). RotorS's position and
velocity gains are forces (it divides by the mass to form an acceleration); its attitude and
rate gains are torques (it divides them by the inertia "to make the tuning independent of the
inertia" and multiplies by the inertia again in its allocation, so tau = -k_R e_R - k_w e_w).
Here they are written as the forces and torques they are, so the units below hold.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields

import numpy as np

from controllers.layout import Layout
from controllers.parameters import param, validate
from controllers.params import DEFAULT_VEHICLE, VehicleParams


@dataclass(frozen=True)
class GainSet:
    """The gains of one medium (air or water)."""

    position_gain_npm: tuple[float, float, float] = param(
        (4.0, 4.0, 6.0), "N/m", 0.0, 200.0, "k_x: force per metre of position error (world x, y, z)")
    velocity_gain_nspm: tuple[float, float, float] = param(
        (4.7, 4.7, 4.7), "N s/m", 0.0, 200.0, "k_v: force per m/s of velocity error")
    integral_gain_npms: tuple[float, float, float] = param(
        (1.0, 1.0, 1.0), "N/(m s)", 0.0, 100.0,
        "k_i: integral force rate per metre of position error (not in the authors' RotorS "
        "controller; removes the steady offset of a mean wind or a buoyancy error)")
    attitude_gain_nmprad: tuple[float, float, float] = param(
        (2.0, 2.3, 0.15), "N m/rad", 0.0, 50.0, "k_R: torque per unit attitude error (body)")
    rate_gain_nmsprad: tuple[float, float, float] = param(
        (0.4, 0.52, 0.18), "N m s/rad", 0.0, 20.0, "k_w: torque per rad/s of rate error (body)")
    max_tilt_deg: float = param(35.0, "deg", 1.0, 89.0, "tilt limit of the thrust axis")
    velocity_tau_s: float = param(
        0.5, "s", 0.02, 10.0, "time constant of the first-order velocity reference model")
    tilt_ramp_force_n: float = param(
        0.0, "N", 0.0, 50.0,
        "vertical force below which the tilt authority ramps to zero (continuity of the thrust "
        "axis where a reversible thrust changes sign; 0 disables)")
    max_yaw_rate_radps: float = param(
        1.25, "rad/s", 0.01, 10.0,
        "yaw reference rate limit (default: the action's largest yaw change, 0.25 rad per 0.2 s "
        "navigation step, so a full yaw action is followed in full)")

    def __post_init__(self) -> None:
        validate(self)


AUTHORS_AIR_GAINS = GainSet()  # the authors' P/D gains, plus our small integral

def water_gains_for(p: VehicleParams, air: GainSet = AUTHORS_AIR_GAINS) -> GainSet:
    """The water set: the air set scaled so each loop keeps its air bandwidth underwater.

    Fully submerged, the vehicle is heavier by its added mass (about +30 % in surge and sway,
    +100 % in heave) and its roll/pitch/yaw inertia grows by the added inertia, so the force
    gains (P, I, D) scale per axis by (m + m_a) / m and the torque gains by (J + J_a) / J. The
    drag and angular damping of water add damping on top. Water-specific: a 25 deg tilt limit
    (the sonar keeps looking ahead, and a hull near the surface stays level), a thrust-axis ramp
    below 0.3 N of vertical force (the thrust reverses near neutral buoyancy), and an integral
    base of (0.5, 0.5, 1.0) N/(m s) before scaling (buoyancy errors are vertical).
    """
    m_ratio = [(p.mass_kg + a) / p.mass_kg for a in p.added_mass_kg]
    j_ratio = [(j + a) / j for j, a in zip(p.inertia_kgm2, p.added_inertia_kgm2, strict=True)]

    def sc(v, r):
        return tuple(float(x * k) for x, k in zip(v, r, strict=True))

    return dataclasses.replace(
        air,
        position_gain_npm=sc(air.position_gain_npm, m_ratio),
        velocity_gain_nspm=sc(air.velocity_gain_nspm, m_ratio),
        integral_gain_npms=sc((0.5, 0.5, 1.0), m_ratio),
        attitude_gain_nmprad=sc(air.attitude_gain_nmprad, j_ratio),
        rate_gain_nmsprad=sc(air.rate_gain_nmsprad, j_ratio),
        max_tilt_deg=25.0,
        tilt_ramp_force_n=0.3,
    )


DEFAULT_WATER_GAINS = water_gains_for(DEFAULT_VEHICLE)

@dataclass(frozen=True)
class ControllerGains:
    """All controller parameters: one GainSet per medium plus the shared ones."""

    air: GainSet = field(default=AUTHORS_AIR_GAINS)
    water: GainSet = field(default=DEFAULT_WATER_GAINS)
    water_enter_fraction: float = param(
        0.6, "1", 0.0, 1.0, "submerged fraction above which the water gains take over")
    water_exit_fraction: float = param(
        0.4, "1", 0.0, 1.0, "submerged fraction below which the air gains take over again")
    position_leash_m: float = param(
        0.5, "m", 0.01, 10.0, "largest position error per axis; the reference is dragged beyond")
    yaw_leash_rad: float = param(0.5, "rad", 0.01, math.pi, "largest yaw error; reference dragged")
    integral_limit_n: float = param(2.0, "N", 0.0, 50.0, "clamp of the integral force per axis")
    air_thrust_floor_fraction: float = param(
        0.1, "1", 0.0, 1.0, "least vertical force in air, as a fraction of weight (rotors spin "
        "forward only, and a thrust axis needs a thrust)")
    reverse_hysteresis_n: float = param(
        0.2, "N", 0.0, 20.0, "vertical force past zero before a reversible thrust changes sign")

    @classmethod
    def for_vehicle(cls, p: VehicleParams, **overrides) -> ControllerGains:
        """Defaults with the water set scaled for this vehicle's added mass and inertia."""
        overrides.setdefault("water", water_gains_for(p))
        return cls(**overrides)

    def __post_init__(self) -> None:
        if not isinstance(self.air, GainSet) or not isinstance(self.water, GainSet):
            raise ValueError("ControllerGains.air and .water must be GainSet instances")
        validate(self)
        if not self.water_exit_fraction < self.water_enter_fraction:
            raise ValueError(
                "ControllerGains: water_exit_fraction must be below water_enter_fraction "
                f"(hysteresis), got {self.water_exit_fraction} >= {self.water_enter_fraction}"
            )


@dataclass(frozen=True)
class InputLimits:
    """What update() accepts; anything else is refused with a reason."""

    max_abs_position_m: float = param(1.0e4, "m", 1.0, 1.0e7, "|position| per axis")
    max_speed_mps: float = param(30.0, "m/s", 0.1, 1000.0, "|velocity| per axis of the state")
    max_angular_rate_radps: float = param(35.0, "rad/s", 0.1, 1000.0, "|body rate| per axis")
    quat_norm_tol: float = param(0.05, "1", 1e-9, 0.5, "allowed | |q| - 1 |")
    max_setpoint_speed_mps: float = param(3.0, "m/s", 0.01, 100.0, "|velocity setpoint| per axis")
    max_setpoint_yaw_rate_radps: float = param(
        1.25, "rad/s", 0.01, 100.0, "|yaw-rate setpoint| (the action's 0.25 rad per 0.2 s step)")
    max_abs_yaw_rad: float = param(100.0, "rad", 3.2, 1e6, "|absolute yaw setpoint| (wrapped)")
    min_dt_s: float = param(1.0e-4, "s", 1e-6, 1.0, "shortest time step")
    max_dt_s: float = param(0.1, "s", 1e-4, 10.0, "longest time step")

    def __post_init__(self) -> None:
        validate(self)
        if not self.min_dt_s < self.max_dt_s:
            raise ValueError("InputLimits: min_dt_s must be below max_dt_s")


# --- the flat gain vector the derivation and the generated C read -----------------------------

_SET_FIELDS = (
    ("kx", 3), ("kv", 3), ("ki", 3), ("kR", 3), ("kw", 3),
    ("tan_tilt", 1), ("tau_v", 1), ("tilt_ramp", 1), ("yaw_rate_max", 1),
)
GAIN_LAYOUT = Layout(
    tuple((f"air_{n}", k) for n, k in _SET_FIELDS)
    + tuple((f"water_{n}", k) for n, k in _SET_FIELDS)
    + (
        ("enter", 1), ("exit", 1), ("leash", 1), ("yaw_leash", 1), ("i_limit", 1),
        ("thrust_floor_n", 1), ("rev_hyst", 1),
    )
)


def _set_values(g: GainSet) -> list[float]:
    return [
        *g.position_gain_npm, *g.velocity_gain_nspm, *g.integral_gain_npms,
        *g.attitude_gain_nmprad, *g.rate_gain_nmsprad,
        math.tan(math.radians(g.max_tilt_deg)), g.velocity_tau_s, g.tilt_ramp_force_n,
        g.max_yaw_rate_radps,
    ]


def gain_vector(g: ControllerGains, weight_n: float) -> np.ndarray:
    """Pack gains into the vector the CasADi function reads (weight_n sets the air floor)."""
    vals = [
        *_set_values(g.air), *_set_values(g.water),
        g.water_enter_fraction, g.water_exit_fraction, g.position_leash_m, g.yaw_leash_rad,
        g.integral_limit_n, g.air_thrust_floor_fraction * weight_n, g.reverse_hysteresis_n,
    ]
    out = np.asarray(vals, dtype=float)
    assert out.size == GAIN_LAYOUT.size
    return out


def describe(obj) -> list[dict]:
    """Rows (name, unit, default, min, max, doc) for docs and a parameter dump."""
    rows = []
    for f in fields(obj):
        if "unit" in f.metadata:
            rows.append(
                {"name": f.name, "value": getattr(obj, f.name), "default": f.default, **f.metadata}
            )
    return rows
