"""SET_POSITION_TARGET_LOCAL_NED -> a guided target in the stack's ENU frame, validated.

type_mask bits (1 = ignore): 0-2 position, 3-5 velocity, 6-8 acceleration, 9 force,
10 yaw, 11 yaw rate. Accepted:

- velocity (all three axes), e.g. 0x05C7 (+ yaw rate), 0x09C7 (+ yaw), 0x0DC7 (heading held),
  0x0FC7 / 0x0DC7 with the force bit, as MAVSDK, MAVROS, DroneKit and pymavlink scripts send;
- position (all three axes), optionally with velocity as a feed-forward, e.g. 0x0DF8, 0x0FF8,
  0x09F8, 0x05F8, 0x0DC0;
- yaw rate or yaw alone with the other fields ignored (0x07FF minus bit 10 or 11): hold
  position and turn.

Acceleration or force targets are refused unless every used acceleration component is zero
(some clients send zeros with the bits clear). Partially masked position or velocity (e.g. only
vx) is refused. Every used field must be finite. Speeds and the yaw rate are clamped to the
GUID_* limits; the controller never sees a NaN from here.

Frames: MAV_FRAME_LOCAL_NED (1) and MAV_FRAME_LOCAL_OFFSET_NED (7, position relative to the
current position); MAV_FRAME_BODY_NED (8), MAV_FRAME_BODY_OFFSET_NED (9) and MAV_FRAME_BODY_FRD
(12): velocity (and a position offset) rotated by the current heading, as ArduPilot does, and the
yaw relative to yaw_base_rad: the autopilot passes its yaw target (ArduPilot adds a relative yaw
to the attitude target's heading), the current heading when it has none yet.
A body-frame velocity is turned into a world velocity once,
when it arrives, and held (ArduPilot's semantics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from controllers.rotation import wrap_pi
from firmware_bridge import frames

FRAME_LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED
FRAME_LOCAL_OFFSET_NED = mavlink.MAV_FRAME_LOCAL_OFFSET_NED
FRAME_BODY_NED = mavlink.MAV_FRAME_BODY_NED
FRAME_BODY_OFFSET_NED = mavlink.MAV_FRAME_BODY_OFFSET_NED
FRAME_BODY_FRD = mavlink.MAV_FRAME_BODY_FRD
LOCAL_FRAMES = (FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED)
BODY_FRAMES = (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED, FRAME_BODY_FRD)

IGNORE_POS = 0b111
IGNORE_VEL = 0b111 << 3
IGNORE_ACC = 0b111 << 6
IGNORE_YAW = 1 << 10
IGNORE_YAW_RATE = 1 << 11

# Lockstep opt-in (firmware_bridge/sitl/lockstep.py, docs/mavlink.md): COMMAND_LONG with this
# command and param1 = 1 makes the sender's time_boot_ms in its setpoints a lockstep stamp.
LOCKSTEP_COMMAND = mavlink.MAV_CMD_USER_1


@dataclass(frozen=True)
class GuidedTarget:
    """What GUIDED follows, in the stack's frames (world ENU, z up; yaw about +z from +x)."""

    velocity_mps: np.ndarray | None  # (3,) world; None: no velocity (position target only)
    position_m: np.ndarray | None  # (3,) world; None: velocity target
    yaw_rad: float | None  # absolute heading target
    yaw_rate_radps: float | None  # heading rate (used when yaw_rad is None)
    stamp_ms: int  # the sender's time_boot_ms (lockstep), 0 if none
    clamped: bool  # a speed or rate was limited

    @property
    def is_velocity(self) -> bool:
        return self.position_m is None


@dataclass(frozen=True)
class Limits:
    max_speed_xy_mps: float
    max_speed_z_mps: float
    max_yaw_rate_radps: float


def _finite(*vals) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals)


def decode_local_ned(msg, position_m, yaw_rad: float, limits: Limits,
                     yaw_base_rad: float | None = None) -> tuple[GuidedTarget | None, str]:
    """(target, "") or (None, reason). position_m and yaw_rad: the vehicle's current pose
    (world ENU), for offset and body frames; yaw_base_rad: what a body-frame yaw is relative to
    (default yaw_rad)."""
    try:
        mask = int(msg.type_mask) & 0x0FFF
        frame = int(msg.coordinate_frame)
        x, y, z = float(msg.x), float(msg.y), float(msg.z)
        vx, vy, vz = float(msg.vx), float(msg.vy), float(msg.vz)
        ax, ay, az = float(msg.afx), float(msg.afy), float(msg.afz)
        yaw, yaw_rate = float(msg.yaw), float(msg.yaw_rate)
        stamp = int(msg.time_boot_ms)
    except (AttributeError, TypeError, ValueError, OverflowError) as err:
        return None, f"malformed: {err}"
    if frame not in LOCAL_FRAMES + BODY_FRAMES:
        return None, f"frame {frame} unsupported (use 1, 7, 8, 9 or 12)"
    pos_bits, vel_bits, acc_bits = mask & IGNORE_POS, mask & IGNORE_VEL, mask & IGNORE_ACC
    if pos_bits not in (0, IGNORE_POS):
        return None, f"type_mask 0x{mask:04X}: position must be used on all three axes or none"
    if vel_bits not in (0, IGNORE_VEL):
        return None, f"type_mask 0x{mask:04X}: velocity must be used on all three axes or none"
    use_pos, use_vel = pos_bits == 0, vel_bits == 0
    use_yaw, use_rate = not mask & IGNORE_YAW, not mask & IGNORE_YAW_RATE
    if acc_bits != IGNORE_ACC:
        used = [a for a, bit in ((ax, 1 << 6), (ay, 1 << 7), (az, 1 << 8)) if not acc_bits & bit]
        if not _finite(*used) or any(a != 0.0 for a in used):
            return None, f"type_mask 0x{mask:04X}: acceleration/force targets unsupported"
    checks = []
    if use_pos:
        checks += [x, y, z]
    if use_vel:
        checks += [vx, vy, vz]
    if use_yaw:
        checks.append(yaw)
    if use_rate:
        checks.append(yaw_rate)
    if not _finite(*checks):
        return None, "non-finite value in a used field"
    if not (use_pos or use_vel or use_yaw or use_rate):
        return None, f"type_mask 0x{mask:04X}: nothing to follow"

    body = frame in BODY_FRAMES
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)

    def to_world(v_ned):
        """NED-like (north/forward, east/right, down) vector -> world ENU."""
        if not body:
            return frames.ned_to_enu(v_ned)
        fwd, right, down = v_ned  # heading-aligned FRD
        return np.array([fwd * cy + right * sy, fwd * sy - right * cy, -down])

    clamped = False
    vel = None
    if use_vel:
        vel = to_world((vx, vy, vz))
        h = math.hypot(vel[0], vel[1])
        if h > limits.max_speed_xy_mps:
            vel[:2] *= limits.max_speed_xy_mps / h
            clamped = True
        if abs(vel[2]) > limits.max_speed_z_mps:
            vel[2] = math.copysign(limits.max_speed_z_mps, vel[2])
            clamped = True
    pos = None
    if use_pos:
        p = to_world((x, y, z))
        if frame == FRAME_LOCAL_NED:
            pos = p
        else:
            pos = np.asarray(position_m, dtype=float) + p
        if not np.isfinite(pos).all() or (np.abs(pos) > 1e6).any():
            return None, "position target out of range"
    yaw_t = rate_t = None
    if use_yaw:
        yaw_enu = -yaw if body else frames.yaw_ned_to_enu(yaw)
        base = yaw_rad if yaw_base_rad is None else yaw_base_rad
        yaw_t = wrap_pi(base + yaw_enu) if body else yaw_enu
    elif use_rate:
        rate_t = -yaw_rate  # about down -> about up
        if abs(rate_t) > limits.max_yaw_rate_radps:
            rate_t = math.copysign(limits.max_yaw_rate_radps, rate_t)
            clamped = True
    if vel is None and pos is None:
        pos = np.asarray(position_m, dtype=float).copy()  # turn in place
    return GuidedTarget(vel, pos, yaw_t, rate_t, max(0, stamp), clamped), ""
