"""Telemetry on the wire, both ways: the SITL encodes sim state and sensor messages into MAVLink,
the companion decodes MAVLink back into controllers.measurements messages (pure numpy, no mujoco).

| stack                         | MAVLink                                                      |
| ---                           | ---                                                          |
| ImuSample (mean since last)   | HIGHRES_IMU: FRD accel (specific force) and gyro, time_usec  |
| AttitudeSample                | ATTITUDE: NED/FRD Euler angles and body rates                 |
| PositionFix (air)             | GPS_RAW_INT: lat/lon/alt on GPS_GLOBAL_ORIGIN, h_acc/v_acc mm |
|                               | fix_type RTK_FIXED (6) for "tank" positioning, 3D (3) "gnss"  |
| UsblFix (water)               | GPS2_RAW (the second GPS, as ArduSub takes a USBL), 3D fix    |
| BaroReading (air)             | SCALED_PRESSURE: press_abs from the altitude (frames.py)      |
| DepthReading (water)          | SCALED_PRESSURE2: press_abs from the depth (ArduSub's Bar30)  |
| the 20 observation ranges     | OBSTACLE_DISTANCE: cm, BODY_FRD, clockwise from the leftmost  |
|                               | beam (distances[i] = beam 19 - i); LASER = LIDAR, ULTRASOUND =|
|                               | sonar; max_distance + 1 = no return (reads 10 m)              |
| closest of the 20 ranges      | DISTANCE_SENSOR: orientation = nearest 45 deg yaw sector      |
| true pose (the SITL's "EKF")  | LOCAL_POSITION_NED                                            |

Barometer and depth sensor noise are not on the wire; the decoder takes them from the noise
profile the companion is configured with (as a real companion knows its sensors' datasheets).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.beams import N_RANGES, RANGE_MAX_M
from controllers.measurements import AttitudeSample, BaroReading, DepthReading, ImuSample, PositionFix, UsblFix
from firmware_bridge import frames

UINT16_MAX = 65535
GPS_FIX_NONE = 1
GPS_FIX_3D = 3
GPS_FIX_RTK_FIXED = 6
SENSOR_LASER = 0  # MAV_DISTANCE_SENSOR_LASER
SENSOR_ULTRASOUND = 1  # MAV_DISTANCE_SENSOR_ULTRASOUND (acoustic: the sonar)
FRAME_BODY_FRD = 12
HIGHRES_FIELDS_ACC_GYRO = 0x3F


def _f(x) -> float:
    return float(x)


def usec(t_s: float) -> int:
    return int(round(float(t_s) * 1e6))


def msec(t_s: float) -> int:
    return int(round(float(t_s) * 1e3)) & 0xFFFFFFFF


# --- encoding (SITL side) -----------------------------------------------------------------------

# The 50 Hz encoders write the frame changes out per component (FRD = (x, -y, -z) of FLU, NED =
# (y, x, -z) of ENU: exactly frames.flu_to_frd / enu_to_ned, without building arrays).

# Each `<name>_fields` gives the field values in the order of pymavlink's <name>_encode (the SITL
# packs them with firmware_bridge.link.FramePacker); `<name>(mav, ...)` is the message object.

def highres_imu_fields(t_s: float, gyro_flu, accel_flu) -> tuple:
    g0, g1, g2 = gyro_flu
    a0, a1, a2 = accel_flu
    return (usec(t_s), float(a0), -float(a1), -float(a2), float(g0), -float(g1), -float(g2),
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 20.0, HIGHRES_FIELDS_ACC_GYRO, 0)


def highres_imu(mav, t_s: float, gyro_flu, accel_flu):
    return mav.highres_imu_encode(*highres_imu_fields(t_s, gyro_flu, accel_flu))


def attitude_fields(t_s: float, quat_wxyz, omega_flu) -> tuple:
    roll, pitch, yaw = frames.attitude_ned(quat_wxyz)
    w0, w1, w2 = omega_flu
    return msec(t_s), roll, pitch, yaw, float(w0), -float(w1), -float(w2)


def attitude(mav, t_s: float, quat_wxyz, omega_flu):
    return mav.attitude_encode(*attitude_fields(t_s, quat_wxyz, omega_flu))


def local_position_ned_fields(t_s: float, pos_enu, vel_enu) -> tuple:
    px, py, pz = pos_enu
    vx, vy, vz = vel_enu
    return msec(t_s), float(py), float(px), -float(pz), float(vy), float(vx), -float(vz)


def local_position_ned(mav, t_s: float, pos_enu, vel_enu):
    return mav.local_position_ned_encode(*local_position_ned_fields(t_s, pos_enu, vel_enu))


def _acc_mm(sigma_m: float) -> int:
    return int(min(max(round(float(sigma_m) * 1e3), 1), 0xFFFFFFFE))


def gps_raw_int(mav, origin: frames.GeoOrigin, fix: PositionFix | None, t_s: float):
    """A fix, or (fix None) a NO_FIX report so ground stations show the outage."""
    return mav.gps_raw_int_encode(*gps_raw_int_fields(origin, fix, t_s))


def gps_raw_int_fields(origin: frames.GeoOrigin, fix: PositionFix | None, t_s: float) -> tuple:
    if fix is None:
        return (usec(t_s), GPS_FIX_NONE, 0, 0, 0, UINT16_MAX, UINT16_MAX, UINT16_MAX, UINT16_MAX, 0, 0, 0, 0, 0, 0,
                0)
    lat, lon, alt = origin.to_geodetic(fix.position_m)
    s = np.asarray(fix.sigma_m, dtype=float)
    ftype = GPS_FIX_RTK_FIXED if fix.source == "tank" else GPS_FIX_3D
    return (usec(fix.t_s), ftype, lat, lon, alt, UINT16_MAX, UINT16_MAX, UINT16_MAX, UINT16_MAX, 255, alt,
            _acc_mm(max(s[0], s[1])), _acc_mm(s[2]), 0, 0, 0)


def gps2_raw(mav, origin: frames.GeoOrigin, fix: UsblFix | None, t_s: float):
    if fix is None:
        return mav.gps2_raw_encode(usec(t_s), GPS_FIX_NONE, 0, 0, 0, UINT16_MAX, UINT16_MAX, UINT16_MAX,
                                   UINT16_MAX, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    lat, lon, alt = origin.to_geodetic(fix.position_m)
    s = np.asarray(fix.sigma_m, dtype=float)
    return mav.gps2_raw_encode(usec(fix.t_s), GPS_FIX_3D, lat, lon, alt, UINT16_MAX, UINT16_MAX, UINT16_MAX,
                               UINT16_MAX, 255, 0, 0, 0, alt, _acc_mm(max(s[0], s[1])), _acc_mm(s[2]), 0, 0)


def scaled_pressure_baro_fields(r: BaroReading) -> tuple:
    return msec(r.t_s), frames.baro_pressure_hpa(r.altitude_m), 0.0, 2000, 0


def scaled_pressure_baro(mav, r: BaroReading):
    return mav.scaled_pressure_encode(*scaled_pressure_baro_fields(r))


def scaled_pressure_depth_fields(r: DepthReading) -> tuple:
    return msec(r.t_s), frames.depth_pressure_hpa(r.depth_m), 0.0, 1500, 0


def scaled_pressure_depth(mav, r: DepthReading):
    return mav.scaled_pressure2_encode(*scaled_pressure_depth_fields(r))


@dataclass(frozen=True)
class RangeLayout:
    """OBSTACLE_DISTANCE metadata of one range sensor's 20 beams (FRD degrees)."""

    angle_offset_deg: float
    increment_deg: float


def obstacle_distance(mav, t_s: float, ranges_m, kind: str, layout: RangeLayout):
    return mav.obstacle_distance_encode(*obstacle_distance_fields(t_s, ranges_m, kind, layout))


def obstacle_distance_fields(t_s: float, ranges_m, kind: str, layout: RangeLayout) -> tuple:
    r = np.asarray(ranges_m, dtype=float)
    max_cm = int(round(RANGE_MAX_M * 100))
    d = [UINT16_MAX] * 72
    for i in range(N_RANGES):
        v = r[N_RANGES - 1 - i]  # clockwise order
        cm = max_cm + 1 if not math.isfinite(v) or v >= RANGE_MAX_M else int(round(max(v, 0.0) * 100))
        d[i] = min(cm, max_cm + 1)
    stype = SENSOR_LASER if kind == "lidar" else SENSOR_ULTRASOUND
    return (usec(t_s), stype, d, 0, 0, max_cm, float(layout.increment_deg), float(layout.angle_offset_deg),
            FRAME_BODY_FRD)


def distance_sensor(mav, t_s: float, ranges_m, kind: str, beam_az_flu_rad):
    return mav.distance_sensor_encode(*distance_sensor_fields(t_s, ranges_m, kind, beam_az_flu_rad))


def distance_sensor_fields(t_s: float, ranges_m, kind: str, beam_az_flu_rad) -> tuple:
    r = np.nan_to_num(np.asarray(ranges_m, dtype=float), nan=RANGE_MAX_M)
    i = int(np.argmin(r))
    az_frd_deg = -math.degrees(float(beam_az_flu_rad[i]))
    orientation = int(round(az_frd_deg / 45.0)) % 8  # MAV_SENSOR_ROTATION_NONE .. YAW_315
    cm = int(round(min(max(r[i], 0.0), RANGE_MAX_M) * 100))
    stype = SENSOR_LASER if kind == "lidar" else SENSOR_ULTRASOUND
    return (msec(t_s), 0, int(RANGE_MAX_M * 100), cm, stype, 0, orientation, 255, 0.0, 0.0, [0.0, 0.0, 0.0, 0.0], 0)


# --- decoding (companion side) ------------------------------------------------------------------

@dataclass(frozen=True)
class DecoderConfig:
    origin: frames.GeoOrigin = frames.GeoOrigin()
    baro_sigma_m: float = 0.10  # controllers.noise tank profile (MS5611 class)
    depth_sigma_m: float = 0.005  # controllers.noise tank profile (Bar30)


def _finite(*xs) -> bool:
    return all(math.isfinite(float(x)) for x in xs)


def decode_measurement(msg, cfg: DecoderConfig):
    """One MAVLink message -> a controllers.measurements message (or None if it is not one, or bad)."""
    t = msg.get_type()
    try:
        if t == "HIGHRES_IMU":
            if int(msg.fields_updated) & HIGHRES_FIELDS_ACC_GYRO != HIGHRES_FIELDS_ACC_GYRO:
                return None
            a = (msg.xacc, msg.yacc, msg.zacc)
            g = (msg.xgyro, msg.ygyro, msg.zgyro)
            if not _finite(*a, *g):
                return None
            return ImuSample(msg.time_usec * 1e-6, frames.frd_to_flu(g), frames.frd_to_flu(a))
        if t == "ATTITUDE":
            if not _finite(msg.roll, msg.pitch, msg.yaw):
                return None
            q = frames.quat_enu_from_attitude_ned(msg.roll, msg.pitch, msg.yaw)
            return AttitudeSample(msg.time_boot_ms * 1e-3, q)
        if t in ("GPS_RAW_INT", "GPS2_RAW"):
            if int(msg.fix_type) < GPS_FIX_3D:
                return None
            p = cfg.origin.to_enu(msg.lat, msg.lon, msg.alt)
            h = max(int(getattr(msg, "h_acc", 0)), 1) * 1e-3
            v = max(int(getattr(msg, "v_acc", 0)), 1) * 1e-3
            sigma = np.array([h, h, v])
            if t == "GPS2_RAW":
                return UsblFix(msg.time_usec * 1e-6, p, sigma)
            src = "tank" if int(msg.fix_type) == GPS_FIX_RTK_FIXED else "gnss"
            return PositionFix(msg.time_usec * 1e-6, p, sigma, src)
        if t == "SCALED_PRESSURE":
            if not _finite(msg.press_abs) or msg.press_abs <= 0:
                return None
            return BaroReading(msg.time_boot_ms * 1e-3, frames.baro_altitude_m(msg.press_abs), cfg.baro_sigma_m)
        if t == "SCALED_PRESSURE2":
            if not _finite(msg.press_abs) or msg.press_abs <= 0:
                return None
            return DepthReading(msg.time_boot_ms * 1e-3, frames.depth_m(msg.press_abs), cfg.depth_sigma_m)
    except (AttributeError, TypeError, ValueError, OverflowError):
        return None
    return None


def decode_ranges(msg) -> tuple[np.ndarray, str] | None:
    """OBSTACLE_DISTANCE -> (20 ranges in the observation's beam order, "lidar"|"sonar")."""
    try:
        d = list(msg.distances)[:N_RANGES]
        max_cm = int(msg.max_distance)
        kind = "lidar" if int(msg.sensor_type) == SENSOR_LASER else "sonar"
    except (AttributeError, TypeError, ValueError):
        return None
    if len(d) < N_RANGES or max_cm <= 0:
        return None
    out = np.empty(N_RANGES)
    for i, cm in enumerate(d):
        if cm == UINT16_MAX:
            return None
        out[N_RANGES - 1 - i] = RANGE_MAX_M if cm > max_cm else min(cm * 0.01, RANGE_MAX_M)
    return out, kind
