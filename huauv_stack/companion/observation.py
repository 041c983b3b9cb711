"""The navigation task's observation and action, defined once (pure numpy, no mujoco), used by
the Gym env in simulation and by the companion-side navigator on a vehicle.

Observation (26): [20 ranges (m, 0..10), previous action (3, policy units in [-1, 1]),
3-D distance to target (m), heading error (rad, [-pi, pi]), elevation angle (rad, [-pi/2, pi/2])].
Action (3, policy units in [-1, 1]): forward speed -> [0, 0.25] m/s, vertical speed ->
[-0.25, 0.25] m/s (world z up), yaw change -> [-0.25, 0.25] rad per 0.2 s step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.beams import N_RANGES, RANGE_MAX_M
from controllers.guided import NAV_STEP_S
from controllers.rotation import wrap_pi

OBS_DIM = 26
ACT_DIM = 3
STEP_S = NAV_STEP_S
MAX_STEPS = 500
ARRIVAL_M = 0.5
COLLISION_RANGE_M = 0.5
MAX_FORWARD_MPS = 0.25
MAX_VERTICAL_MPS = 0.25
MAX_YAW_STEP_RAD = 0.25

OBS_LOW = np.array([0.0] * N_RANGES + [-1.0] * 3 + [0.0, -math.pi, -math.pi / 2], dtype=np.float32)
OBS_HIGH = np.array([RANGE_MAX_M] * N_RANGES + [1.0] * 3 + [30.0, math.pi, math.pi / 2], dtype=np.float32)


def target_values(position_m, yaw_rad: float, target_m) -> np.ndarray:
    """(3-D distance, heading error = bearing - yaw wrapped, elevation angle) to the target."""
    d = np.asarray(target_m, float) - np.asarray(position_m, float)
    horiz = math.hypot(d[0], d[1])
    return np.array(
        [math.sqrt(horiz * horiz + d[2] * d[2]), wrap_pi(math.atan2(d[1], d[0]) - yaw_rad), math.atan2(d[2], horiz)]
    )


TARGET_DISTANCE_INDEX = N_RANGES + ACT_DIM  # where the 3-D distance to the target sits
HEADING_INDEX = TARGET_DISTANCE_INDEX + 1  # where the heading error to the target sits (rad)


def target_distance_m(obs) -> float:
    """The observation's 3-D distance to the target (m)."""
    return float(np.asarray(obs)[TARGET_DISTANCE_INDEX])


def build_observation(ranges_m: np.ndarray, prev_action: np.ndarray, target_vals: np.ndarray) -> np.ndarray:
    obs = np.concatenate([np.clip(ranges_m, 0.0, RANGE_MAX_M), prev_action, target_vals]).astype(np.float32)
    return np.clip(obs, OBS_LOW, OBS_HIGH)


def check_observation(obs, dim: int = OBS_DIM) -> np.ndarray:
    """A policy's input as float32, refused with the reason when its shape or values are wrong."""
    x = np.asarray(obs, np.float32)
    if x.shape != (dim,):
        raise ValueError(f"observation must have shape ({dim},), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("observation contains NaN or inf")
    return x


class ActionError(ValueError):
    """An action the env or the navigator refuses (NaN, wrong shape, out of [-1, 1])."""


def check_action(action) -> np.ndarray:
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (ACT_DIM,):
        raise ActionError(f"action must have shape (3,), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ActionError(f"action contains NaN or inf: {a.tolist()}")
    if np.any(np.abs(a) > 1.0 + 1e-6):
        raise ActionError(f"action outside [-1, 1]: {a.tolist()}")
    return np.clip(a, -1.0, 1.0)


@dataclass(frozen=True)
class VelocityCommand:
    """What one action means physically, for the inner loop (world z up; yaw change per step)."""

    forward_mps: float
    vertical_mps: float
    yaw_change_rad: float

    def world_velocity(self, yaw_rad: float) -> np.ndarray:
        return np.array(
            [self.forward_mps * math.cos(yaw_rad), self.forward_mps * math.sin(yaw_rad), self.vertical_mps]
        )

    @property
    def yaw_rate_radps(self) -> float:
        return self.yaw_change_rad / STEP_S


def scale_action(action) -> VelocityCommand:
    a = check_action(action)
    return VelocityCommand(
        forward_mps=float((a[0] + 1.0) / 2.0 * MAX_FORWARD_MPS),
        vertical_mps=float(a[1] * MAX_VERTICAL_MPS),
        yaw_change_rad=float(a[2] * MAX_YAW_STEP_RAD),
    )


def unscale_command(cmd: VelocityCommand) -> np.ndarray:
    """Inverse of scale_action (the BBA thinks in physical units)."""
    return np.clip(
        np.array(
            [
                cmd.forward_mps / MAX_FORWARD_MPS * 2.0 - 1.0,
                cmd.vertical_mps / MAX_VERTICAL_MPS,
                cmd.yaw_change_rad / MAX_YAW_STEP_RAD,
            ]
        ),
        -1.0,
        1.0,
    )
