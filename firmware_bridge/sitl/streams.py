"""The SITL's telemetry streams: ONE table (message id from pymavlink, name, default rate in
vehicle Hz, encoder), in the order the messages go out within a tick (LOCAL_POSITION_NED last,
so a companion that steps on it has everything of that tick already). docs/mavlink.md lists
them. An encoder is `enc(ap, forced)`; it sends nothing when it has nothing new (a sensor
stream between samples) unless `forced` (MAV_CMD_REQUEST_MESSAGE).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from controllers.beams import N_RANGES
from controllers.rotation import yaw_of_quat
from firmware_bridge import frames, telemetry
from firmware_bridge.link import FramePacker
from firmware_bridge.sitl import health

M = mavlink
# AUTOPILOT_VERSION capabilities: PARAM_FLOAT | COMMAND_INT | SET_POSITION_TARGET_LOCAL_NED | MAVLINK2
CAPABILITIES = (M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2)


# the periodic streams, packed from their field values (FramePacker: the same bytes as pymavlink's)
_P_ATTITUDE = FramePacker(M.MAVLink_attitude_message)
_P_LOCAL_POSITION = FramePacker(M.MAVLink_local_position_ned_message)
_P_HIGHRES_IMU = FramePacker(M.MAVLink_highres_imu_message)
_P_PRESSURE = FramePacker(M.MAVLink_scaled_pressure_message)
_P_PRESSURE2 = FramePacker(M.MAVLink_scaled_pressure2_message)
_P_GPS_RAW = FramePacker(M.MAVLink_gps_raw_int_message)
_P_GLOBAL_POSITION = FramePacker(M.MAVLink_global_position_int_message)
_P_OBSTACLE_DISTANCE = FramePacker(M.MAVLink_obstacle_distance_message)
_P_DISTANCE_SENSOR = FramePacker(M.MAVLink_distance_sensor_message)
_P_POSITION_TARGET = FramePacker(M.MAVLink_position_target_local_ned_message)


def ticks_of_hz(hz: float, dt_s: float) -> int:
    """A rate as an interval in control ticks (0: off)."""
    if hz <= 0:
        return 0
    return max(1, int(round(1.0 / (hz * dt_s))))


def ticks_of_us(interval_us: float, dt_s: float) -> int:
    return max(1, int(round(interval_us * 1e-6 / dt_s)))


def _sat16(n: int) -> int:
    return int(min(max(n, 0), 65535))


@dataclass(frozen=True)
class Stream:
    id: int
    name: str
    rate_hz: float  # default, vehicle time; 0 = off until requested
    encode: Callable  # (ap, forced) -> None


def _heartbeat(ap, forced):
    base = (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
            | M.MAV_MODE_FLAG_GUIDED_ENABLED)
    if ap.armed:
        base |= M.MAV_MODE_FLAG_SAFETY_ARMED
    status = M.MAV_STATE_CRITICAL if ap.failsafe else M.MAV_STATE_ACTIVE if ap.armed else M.MAV_STATE_STANDBY
    ap.mav.heartbeat_send(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base, ap.custom_mode, status, 3)


def _sys_status(ap, forced):
    ls, s, b = ap.link.stats, ap.stats, ap.battery
    drop = int(10000 * ls.bad_datagrams / ls.datagrams) if ls.datagrams else 0
    ap.mav.sys_status_send(health.SENSORS, health.SENSORS, health.health_bits(ap.health()), 0,
                           _sat16(round(b.voltage_v * 1e3)), int(round(b.current_a * 100)),
                           int(round(100 * b.remaining)), _sat16(drop), _sat16(ls.bad_datagrams),
                           _sat16(ls.bad_frames), _sat16(s.rejected), _sat16(s.handler_errors), _sat16(s.failsafes),
                           0, 0, 0)


def _battery_status(ap, forced):
    b = ap.battery
    cells = [int(round(b.voltage_v / b.model.cells * 1000))] * b.model.cells + [65535] * (10 - b.model.cells)
    ap.mav.battery_status_send(0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 32767, cells,
                               int(round(b.current_a * 100)), int(round(b.consumed_mah)),
                               int(round(b.energy_j / 100)), int(round(100 * b.remaining)))


def _extended_sys_state(ap, forced):
    ap.mav.extended_sys_state_send(M.MAV_VTOL_STATE_UNDEFINED, ap.landed_state())


def _attitude(ap, forced):
    att, sim = ap.sensors.att, ap.sim
    q = att.quat_wxyz if att is not None else sim.d.qpos[3:7]
    ta = att.t_s if att is not None else ap.t
    ap.link.send_fields(_P_ATTITUDE, *telemetry.attitude_fields(ta, q, sim.d.qvel[3:6]))


def _attitude_quaternion(ap, forced):
    sim = ap.sim
    qn = frames.rot_to_quat(frames.rot_enu_flu_to_ned_frd(frames.quat_to_rot(sim.d.qpos[3:7])))
    w = frames.flu_to_frd(sim.d.qvel[3:6])
    ap.mav.attitude_quaternion_send(telemetry.msec(ap.t), *(float(c) for c in qn), float(w[0]), float(w[1]),
                                    float(w[2]), [0.0, 0.0, 0.0, 0.0])


def _local_position(ap, forced):
    d = ap.sim.d
    ap.link.send_fields(_P_LOCAL_POSITION, *telemetry.local_position_ned_fields(ap.t, d.qpos[0:3], d.qvel[0:3]))


def _global_position(ap, forced):
    """GLOBAL_POSITION_INT: the vehicle's own position (ground truth, as LOCAL_POSITION_NED) on
    the geodetic origin; relative_alt above home (the water surface below the spawn point)."""
    p, v = ap.sim.d.qpos[0:3], ap.sim.d.qvel[0:3]
    lat, lon, alt = ap.cfg.origin.to_geodetic(p)
    vn = frames.enu_to_ned(v)
    hdg = math.degrees(frames.yaw_enu_to_ned(yaw_of_quat(ap.sim.d.qpos[3:7]))) % 360.0
    ap.link.send_fields(_P_GLOBAL_POSITION, telemetry.msec(ap.t), lat, lon, alt,
                        int(round((p[2] - ap.home[2]) * 1e3)), *(int(round(float(c) * 100)) for c in vn),
                        int(round(hdg * 100)) % 36000)


def _mean3(rows) -> tuple[float, float, float]:
    """np.mean(rows, axis=0) of a few 3-vectors, bit for bit (numpy adds the rows in order from
    the first and divides by n), without building an array."""
    x, y, z = (float(c) for c in rows[0])
    for r in rows[1:]:
        x += float(r[0])
        y += float(r[1])
        z += float(r[2])
    n = len(rows)
    return x / n, y / n, z / n


def _highres_imu(ap, forced):
    s = ap.sensors
    if s.imu:
        ap.link.send_fields(_P_HIGHRES_IMU, *telemetry.highres_imu_fields(
            s.imu[-1].t_s, _mean3([m.gyro_radps for m in s.imu]), _mean3([m.accel_mps2 for m in s.imu])))
        s.imu = []


def _fix(mid: int, ap, forced):
    s, t = ap.sensors, ap.t
    gps = mid == M.MAVLINK_MSG_ID_GPS_RAW_INT
    fix, last_t = (s.pos_fix, s.pos_fix_t) if gps else (s.usbl_fix, s.usbl_fix_t)
    if fix is not None:
        _send_fix(ap, gps, fix, t)
    elif forced or (t - last_t > 1.0 and t - s.nofix_sent.get(mid, -math.inf) >= 1.0):
        s.nofix_sent[mid] = t
        _send_fix(ap, gps, None, t)
    if gps:
        s.pos_fix = None
    else:
        s.usbl_fix = None


def _send_fix(ap, gps: bool, fix, t: float) -> None:
    if gps:
        ap.link.send_fields(_P_GPS_RAW, *telemetry.gps_raw_int_fields(ap.cfg.origin, fix, t))
    else:
        ap.mav.send(telemetry.gps2_raw(ap.mav, ap.cfg.origin, fix, t))


def _gps_raw(ap, forced):
    _fix(M.MAVLINK_MSG_ID_GPS_RAW_INT, ap, forced)


def _gps2_raw(ap, forced):
    _fix(M.MAVLINK_MSG_ID_GPS2_RAW, ap, forced)


def _baro(ap, forced):
    if ap.sensors.baro is not None:
        ap.link.send_fields(_P_PRESSURE, *telemetry.scaled_pressure_baro_fields(ap.sensors.baro))
        ap.sensors.baro = None


def _depth(ap, forced):
    if ap.sensors.depth is not None:
        ap.link.send_fields(_P_PRESSURE2, *telemetry.scaled_pressure_depth_fields(ap.sensors.depth))
        ap.sensors.depth = None


def _ranges(ap):
    s = ap.sensors
    if s.ranges is None or s.ranges_t != ap.t:
        s.ranges = ap.sim.obs_ranges()
        s.ranges_t = ap.t
    return s.ranges


def _obstacle_distance(ap, forced):
    r, kind = _ranges(ap)
    layout = ap.range_layouts.get(kind, telemetry.RangeLayout(0.0, 0.0))
    ap.link.send_fields(_P_OBSTACLE_DISTANCE, *telemetry.obstacle_distance_fields(ap.t, r, kind, layout))


def _distance_sensor(ap, forced):
    r, kind = _ranges(ap)
    az = ap.beam_az.get(kind, np.zeros(N_RANGES))
    ap.link.send_fields(_P_DISTANCE_SENSOR, *telemetry.distance_sensor_fields(ap.t, r, kind, az))


def send_position_target(ap) -> None:
    """POSITION_TARGET_LOCAL_NED: the setpoint in force (NED velocity, yaw or yaw rate)."""
    sp = ap.setpoint
    v = frames.enu_to_ned(sp.velocity_mps)
    mask = 0x0DC7
    yaw = yaw_rate = 0.0
    if not math.isnan(sp.yaw_rad):
        mask, yaw = 0x09C7, frames.yaw_enu_to_ned(sp.yaw_rad)
    elif not math.isnan(sp.yaw_rate_radps):
        mask, yaw_rate = 0x05C7, -sp.yaw_rate_radps
    ap.link.send_fields(_P_POSITION_TARGET, telemetry.msec(ap.t), M.MAV_FRAME_LOCAL_NED, mask, 0.0, 0.0, 0.0,
                        float(v[0]), float(v[1]), float(v[2]), 0.0, 0.0, 0.0, yaw, yaw_rate)


def _position_target(ap, forced):
    if ap.armed:
        send_position_target(ap)


def _gps_global_origin(ap, forced):
    lat, lon, alt = ap.cfg.origin.to_geodetic((0.0, 0.0, 0.0))
    ap.mav.gps_global_origin_send(lat, lon, alt, telemetry.usec(ap.t))


def _home_position(ap, forced):
    lat, lon, alt = ap.cfg.origin.to_geodetic(ap.home)
    hn = frames.enu_to_ned(ap.home)
    ap.mav.home_position_send(lat, lon, alt, float(hn[0]), float(hn[1]), float(hn[2]), [1.0, 0.0, 0.0, 0.0],
                              0.0, 0.0, 0.0, telemetry.usec(ap.t))


STREAMS: tuple[Stream, ...] = (
    Stream(M.MAVLINK_MSG_ID_HEARTBEAT, "HEARTBEAT", 1.0, _heartbeat),
    Stream(M.MAVLINK_MSG_ID_SYS_STATUS, "SYS_STATUS", 1.0, _sys_status),
    Stream(M.MAVLINK_MSG_ID_BATTERY_STATUS, "BATTERY_STATUS", 1.0, _battery_status),
    Stream(M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, "EXTENDED_SYS_STATE", 1.0, _extended_sys_state),
    # the mean of the IMU samples since the last one
    Stream(M.MAVLINK_MSG_ID_HIGHRES_IMU, "HIGHRES_IMU", 50.0, _highres_imu),
    Stream(M.MAVLINK_MSG_ID_ATTITUDE, "ATTITUDE", 50.0, _attitude),
    Stream(M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, "ATTITUDE_QUATERNION", 0.0, _attitude_quaternion),
    # air positioning: sent as fixes arrive, NO_FIX at 1 Hz without
    Stream(M.MAVLINK_MSG_ID_GPS_RAW_INT, "GPS_RAW_INT", 10.0, _gps_raw),
    Stream(M.MAVLINK_MSG_ID_GPS2_RAW, "GPS2_RAW", 2.0, _gps2_raw),  # USBL, as above
    Stream(M.MAVLINK_MSG_ID_SCALED_PRESSURE, "SCALED_PRESSURE", 50.0, _baro),  # barometer, in air
    Stream(M.MAVLINK_MSG_ID_SCALED_PRESSURE2, "SCALED_PRESSURE2", 50.0, _depth),  # depth sensor, in water
    Stream(M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE, "OBSTACLE_DISTANCE", 5.0, _obstacle_distance),  # the 20 ranges
    Stream(M.MAVLINK_MSG_ID_DISTANCE_SENSOR, "DISTANCE_SENSOR", 5.0, _distance_sensor),  # the closest
    # and once at the tick a new setpoint is actuated
    Stream(M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, "POSITION_TARGET_LOCAL_NED", 10.0, _position_target),
    Stream(M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, "GPS_GLOBAL_ORIGIN", 0.2, _gps_global_origin),
    Stream(M.MAVLINK_MSG_ID_HOME_POSITION, "HOME_POSITION", 0.2, _home_position),
    Stream(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, "GLOBAL_POSITION_INT", 10.0, _global_position),
    Stream(M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, "LOCAL_POSITION_NED", 50.0, _local_position),
)
BY_ID: dict[int, Stream] = {s.id: s for s in STREAMS}
DEFAULT_RATES_HZ: dict[int, float] = {s.id: s.rate_hz for s in STREAMS}
STREAM_NAMES: dict[int, str] = {s.id: s.name for s in STREAMS}


def send_due(ap, also: tuple[int, ...] = ()) -> None:
    """The streams due at this tick (the chunking lands on every due tick), and those in `also`
    (the lockstep snapshot at a boundary), in table order: LOCAL_POSITION_NED last."""
    n = ap.stats.ticks
    if also:
        for s in STREAMS:
            k = ap.intervals.get(s.id, 0)
            if (k and n % k == 0) or s.id in also:
                s.encode(ap, False)
                ap.sent_at[s.id] = n
        return
    key, plan = ap.due_plan
    now = tuple(ap.intervals.items())
    if now != key:  # the enabled streams in table order, rebuilt when an interval changes
        plan = tuple((s.encode, s.id, k) for s in STREAMS if (k := ap.intervals.get(s.id, 0)))
        ap.due_plan = (now, plan)
    sent_at = ap.sent_at
    for encode, mid, k in plan:
        if n % k == 0:
            encode(ap, False)
            sent_at[mid] = n


def send_stream(ap, mid: int, forced: bool = False) -> None:
    BY_ID[mid].encode(ap, forced)


def send_snapshot(ap) -> None:
    """The lockstep snapshot of this instant, what of it has not gone out at this tick."""
    n = ap.stats.ticks
    for mid in LOCKSTEP_SNAPSHOT:
        if ap.sent_at.get(mid) != n:
            BY_ID[mid].encode(ap, False)
            ap.sent_at[mid] = n


def send_autopilot_version(ap) -> None:
    ap.mav.autopilot_version_send(CAPABILITIES, (0 << 24) | (1 << 16), 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                  0, 0, ap.cfg.sysid, [0] * 18)


# what a companion waiting at a lockstep boundary needs of that instant (LOCAL_POSITION_NED last).
# Sent in the boundary tick's own datagram, before its LOCAL_POSITION_NED: a companion that
# answers on that LOCAL_POSITION_NED has the ranges of the same instant, whatever the scheduling
# (sent after it, they raced the answer: the navigator sometimes stepped on ranges up to 0.18 s
# old, the 5 Hz stream's, and the mission was not reproducible).
LOCKSTEP_SNAPSHOT = (M.MAVLINK_MSG_ID_HEARTBEAT, M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE,
                     M.MAVLINK_MSG_ID_DISTANCE_SENSOR, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED)
