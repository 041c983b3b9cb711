"""EKF relative localization: position, velocity and accelerometer bias from the IMU (with the
autopilot's attitude), positioning in air, USBL and depth underwater, barometer in air.

Runs on numpy, scipy and filterpy only (no mujoco, no torch; casadi only to regenerate the
model). See docs/ekf.md.
"""

from huauv_stack.companion.ekf.filter import (
    Innovation,
    RelativeEkf,
    UpdateResult,
    initial_covariance,
    predict,
    process_noise_diag,
    update,
)
from huauv_stack.companion.ekf.params import EkfParams
from huauv_stack.companion.ekf.relative import RelativeTarget, relative_target

__all__ = [
    "EkfParams",
    "Innovation",
    "RelativeEkf",
    "RelativeTarget",
    "UpdateResult",
    "initial_covariance",
    "predict",
    "process_noise_diag",
    "relative_target",
    "update",
]
