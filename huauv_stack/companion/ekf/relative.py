"""The observation's three target values from a position estimate, with first-order uncertainty.

    distance      = |target - p|                                          (m)
    heading error = wrap(atan2(dy, dx) - yaw) in [-pi, pi]                 (rad)
    elevation     = atan2(dz, hypot(dx, dy)) in [-pi/2, pi/2]              (rad)

cov = J diag(P_pp, var_yaw) J^T with J = d(values)/d(p, yaw) from the CasADi model
(`model.relative`). Where the target lies (within 1 um) straight above or below the estimate,
the bearing has no meaning: the heading error is reported as 0 with the variance of a uniform
angle, pi^2 / 3, and the elevation as +-pi/2 (0 on the target) with that variance too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from huauv_stack.companion.ekf import _generated as gen

_UNIFORM_ANGLE_VAR = math.pi**2 / 3.0
_DEGENERATE_M = 1e-6


@dataclass(frozen=True)
class RelativeTarget:
    distance_m: float
    heading_error_rad: float
    elevation_rad: float
    cov: np.ndarray  # (3, 3) over (distance, heading error, elevation)

    @property
    def values(self) -> np.ndarray:
        return np.array([self.distance_m, self.heading_error_rad, self.elevation_rad])

    @property
    def sigma(self) -> np.ndarray:
        return np.sqrt(np.diag(self.cov))


def relative_target(
    position_m, position_cov, yaw_rad: float, yaw_var: float, target_m
) -> RelativeTarget:
    p = np.asarray(position_m, float).reshape(3)
    t = np.asarray(target_m, float).reshape(3)
    P = np.asarray(position_cov, float).reshape(3, 3)
    d = t - p
    if math.hypot(d[0], d[1]) < _DEGENERATE_M:
        dist = float(np.linalg.norm(d))
        elev = 0.0 if dist < _DEGENERATE_M else math.copysign(math.pi / 2, d[2])
        dist_var = float(np.trace(P)) if dist < _DEGENERATE_M else float(P[2, 2])
        cov = np.diag([dist_var, _UNIFORM_ANGLE_VAR, _UNIFORM_ANGLE_VAR])
        return RelativeTarget(dist, 0.0, elev, cov)
    z, J = gen.relative(p, yaw_rad, t)
    Sigma = np.zeros((4, 4))
    Sigma[:3, :3] = P
    Sigma[3, 3] = yaw_var
    cov = J @ Sigma @ J.T
    return RelativeTarget(float(z[0]), float(z[1]), float(z[2]), 0.5 * (cov + cov.T))
