"""Angles and quaternions shared by every layer: one heading, one wrap (docs/design.md).

Quaternions are (w, x, y, z), body FLU -> world ENU. The heading of a tilted body is the
direction of its body x axis projected on the horizontal: the ZYX Euler yaw, which is also what
MAVLink's ATTITUDE.yaw means (after the ENU/NED conversion at the bridge).
"""

from __future__ import annotations

import math


def wrap_pi(angle_rad: float) -> float:
    """angle_rad wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % math.tau - math.pi


def yaw_of_quat(quat_wxyz) -> float:
    """Heading (rad, ENU: 0 along world x, counter-clockwise positive) of a body->world quaternion:
    atan2(R10, R00), the ZYX yaw, for a unit quaternion."""
    w, x, y, z = (float(c) for c in quat_wxyz)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
