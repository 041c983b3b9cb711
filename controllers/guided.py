"""Guidance laws between a navigation target and the velocity controller: pure functions, world
ENU frame (z up), no state. The SITL autopilot (firmware_bridge/sitl) calls them every control
tick for GUIDED position targets, RTL and LAND; docs/design.md places them here because they are
control laws, not MAVLink glue.

Also the navigation step: NAV_STEP_S is the period of the companion's decisions (the task's
0.2 s step, observation.STEP_S, and the SITL's lockstep period); NAV_YAW_RATE_MAX_RADPS the
yaw rate of the largest yaw change the action allows (0.25 rad per step), which the bridge's
GUID_YAWR_MAX defaults to.
"""

from __future__ import annotations

import math

import numpy as np

NAV_STEP_S = 0.2  # s, one navigation step (decision period)
NAV_YAW_CHANGE_MAX_RAD = 0.25  # rad per step, the action's yaw bound
NAV_YAW_RATE_MAX_RADPS = NAV_YAW_CHANGE_MAX_RAD / NAV_STEP_S  # 1.25 rad/s


def limit_velocity(v_mps, max_xy_mps: float, max_z_mps: float) -> np.ndarray:
    """v with its horizontal norm limited to max_xy_mps and its vertical part to +/-max_z_mps."""
    v = np.array(v_mps, dtype=float)
    h = math.hypot(v[0], v[1])
    if h > max_xy_mps:
        v[:2] *= max_xy_mps / h
    v[2] = min(max(v[2], -max_z_mps), max_z_mps)
    return v


def position_velocity(target_m, position_m, gain_ps: float, max_xy_mps: float, max_z_mps: float,
                      feedforward_mps=None) -> np.ndarray:
    """The position P-loop: velocity = gain * (target - position) (+ feed-forward), limited."""
    v = gain_ps * (np.asarray(target_m, float) - np.asarray(position_m, float))
    if feedforward_mps is not None:
        v = v + np.asarray(feedforward_mps, float)
    return limit_velocity(v, max_xy_mps, max_z_mps)


def return_velocity(position_m, home_xy_m, return_z_m: float, gain_ps: float, max_xy_mps: float,
                    max_z_mps: float, tolerance_m: float = 0.2) -> tuple[np.ndarray, str]:
    """RTL: (velocity, phase). Below the return altitude: climb straight up (surfacing first
    when underwater, which the same climb does); then fly to home at that altitude; there, hold.
    phase is "climb", "return" or "hold"."""
    p = np.asarray(position_m, float)
    home = np.array([home_xy_m[0], home_xy_m[1], return_z_m], float)
    dist_xy = math.hypot(home[0] - p[0], home[1] - p[1])
    if p[2] < return_z_m - tolerance_m and dist_xy > tolerance_m:
        v = position_velocity((p[0], p[1], return_z_m), p, gain_ps, max_xy_mps, max_z_mps)
        v[:2] = 0.0
        v[2] = max(v[2], min(max_z_mps, 0.5 * max_z_mps + gain_ps * (return_z_m - p[2])))
        return v, "climb"
    v = position_velocity(home, p, gain_ps, max_xy_mps, max_z_mps)
    return v, "return" if dist_xy > tolerance_m or abs(p[2] - return_z_m) > tolerance_m else "hold"


def land_velocity(position_m, hold_xy_m, water_z_m: float, speed_mps: float, gain_ps: float,
                  max_xy_mps: float) -> np.ndarray:
    """LAND: hold the horizontal position, move vertically at speed_mps toward the water
    surface (down from the air, up from under water)."""
    p = np.asarray(position_m, float)
    v = position_velocity((hold_xy_m[0], hold_xy_m[1], p[2]), p, gain_ps, max_xy_mps, speed_mps)
    v[2] = -speed_mps if p[2] >= water_z_m else speed_mps
    return v
