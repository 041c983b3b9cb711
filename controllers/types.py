"""Typed, frozen messages at the controller boundary (PX4 style: NaN means "unset").

Frames: world ENU-like with z up; body FLU. Quaternions are (w, x, y, z), body to world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class VehicleState:
    """What the inner loop knows about the vehicle (ground truth in sim, estimate on hardware)."""

    position_m: np.ndarray  # (3,) world
    velocity_mps: np.ndarray  # (3,) world
    quat_wxyz: np.ndarray  # (4,) body -> world
    angular_velocity_radps: np.ndarray  # (3,) body
    submerged_fraction: float  # hull volume fraction below the surface, [0, 1]
    rotor_in_water: tuple[bool, bool, bool, bool]  # per rotor: immersion above one half
    # Per rotor, the fraction of its water thrust the rotor develops at its depth (0 in air, 1
    # deep; the sim's ventilation curve, docs/physics.md). None: taken from rotor_in_water.
    rotor_wet_fraction: tuple[float, float, float, float] | None = None


@dataclass(frozen=True)
class VelocitySetpoint:
    """The navigation layer's command. Any NaN component means "hold" for that axis."""

    velocity_mps: np.ndarray  # (3,) world frame, z up
    yaw_rate_radps: float = float("nan")  # used when yaw_rad is NaN
    yaw_rad: float = float("nan")  # absolute yaw target (a yaw-change setpoint is added to yaw)


@dataclass(frozen=True)
class RotorCommand:
    """Signed rotor speed commands, rad/s, in the rotor order of VehicleParams."""

    rotor_speed_radps: np.ndarray  # (4,)
