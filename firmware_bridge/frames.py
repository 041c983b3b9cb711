"""Frame and unit conversions at the MAVLink edge, and nowhere else (pure numpy, no mujoco).

Inside the stack: world ENU-like, z up (x east, y north), body FLU (x forward, y left, z up),
quaternions (w, x, y, z) body -> world, yaw measured from +x counter-clockwise.
On MAVLink: local NED (x north, y east, z down), body FRD, Euler angles ZYX (roll, pitch, yaw
with yaw from north, clockwise).

    NED = (y_enu, x_enu, -z_enu)          FRD = (x_flu, -y_flu, -z_flu)
    yaw_ned = pi/2 - yaw_enu              yaw rate (about down) = -yaw rate (about up)

Positions also go out as GPS-style fixes (GPS_RAW_INT / GPS2_RAW) on a local tangent plane at
a documented origin, and pressures (SCALED_PRESSURE*) from depth and barometric altitude; the
inverse of every encoding is here too, so the companion decodes with the same constants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.rotation import wrap_pi

# ENU <-> NED is a symmetric permutation with a sign: its own inverse.
_T_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_F_FLU_FRD = np.diag([1.0, -1.0, -1.0])


def enu_to_ned(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return np.array([v[1], v[0], -v[2]])


def ned_to_enu(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return np.array([v[1], v[0], -v[2]])


def flu_to_frd(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return np.array([v[0], -v[1], -v[2]])


frd_to_flu = flu_to_frd  # its own inverse


def yaw_enu_to_ned(yaw_enu: float) -> float:
    return wrap_pi(math.pi / 2 - yaw_enu)


def yaw_ned_to_enu(yaw_ned: float) -> float:
    return wrap_pi(math.pi / 2 - yaw_ned)


def quat_to_rot(q) -> np.ndarray:
    w, x, y, z = (float(c) for c in q)
    n = w * w + x * x + y * y + z * z
    s = 2.0 / n if n > 0 else 0.0
    return np.array([
        [1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
        [s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)],
        [s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)],
    ])


def rot_to_quat(R) -> np.ndarray:
    """(w, x, y, z) with w >= 0 of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def rot_enu_flu_to_ned_frd(R_enu_flu) -> np.ndarray:
    return _T_ENU_NED @ np.asarray(R_enu_flu, dtype=float) @ _F_FLU_FRD


rot_ned_frd_to_enu_flu = rot_enu_flu_to_ned_frd  # the same similarity, both ways


def euler_zyx(R) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a body -> world rotation, ZYX order (MAVLink ATTITUDE)."""
    R = np.asarray(R, dtype=float)
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw


def rot_from_euler_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def attitude_ned(quat_wxyz_enu_flu) -> tuple[float, float, float]:
    """MAVLink ATTITUDE (roll, pitch, yaw) from a stack quaternion: euler_zyx of
    rot_enu_flu_to_ned_frd(quat_to_rot(q)), written out for the five matrix entries it needs
    (the SITL encodes this at 50 Hz). Bit for bit the matrix form, signed zeros included: the
    `+ 0.0` gives the +0 that the matrix products give where an entry is zero
    (tests/test_sitl.py checks both forms agree)."""
    w, x, y, z = (float(c) for c in quat_wxyz_enu_flu)
    n = w * w + x * x + y * y + z * z
    s = 2.0 / n if n > 0 else 0.0
    r00 = 1 - s * (y * y + z * z)
    r10 = s * (x * y + w * z)
    r20 = s * (x * z - w * y)
    r21 = s * (y * z + w * x)
    r22 = 1 - s * (x * x + y * y)
    # R_ned_frd = T R F: [0, 0] = r10, [1, 0] = r00, [2, 0] = -r20, [2, 1] = r21, [2, 2] = r22
    pitch = math.asin(max(-1.0, min(1.0, -(-r20 + 0.0))))
    roll = math.atan2(r21 + 0.0, r22 + 0.0)
    yaw = math.atan2(r00 + 0.0, r10 + 0.0)
    return roll, pitch, yaw


def attitude_ned_matrix_form(quat_wxyz_enu_flu) -> tuple[float, float, float]:
    """attitude_ned as the matrix composition it equals (the reference the test compares)."""
    return euler_zyx(rot_enu_flu_to_ned_frd(quat_to_rot(quat_wxyz_enu_flu)))


def quat_enu_from_attitude_ned(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """The stack quaternion (body FLU -> world ENU) of a MAVLink ATTITUDE."""
    return rot_to_quat(rot_ned_frd_to_enu_flu(rot_from_euler_zyx(roll, pitch, yaw)))


# --- geodetic: a local tangent plane at a fixed origin -------------------------------------------

_WGS84_A = 6378137.0
_WGS84_E2 = 6.69437999014e-3


@dataclass(frozen=True)
class GeoOrigin:
    """Where world (0, 0, 0) is on the Earth: the water surface at the tank centre.

    The default is the paper's authors' lab at FURG, Rio Grande, Brazil; only differences from
    the origin matter, and both ends of the link use the GPS_GLOBAL_ORIGIN the SITL publishes."""

    lat_deg: float = -32.0750
    lon_deg: float = -52.1650
    alt_m: float = 0.0  # AMSL of the water surface

    def _radii(self) -> tuple[float, float]:
        s = math.sin(math.radians(self.lat_deg))
        d = 1.0 - _WGS84_E2 * s * s
        meridian = _WGS84_A * (1.0 - _WGS84_E2) / d**1.5
        normal = _WGS84_A / math.sqrt(d)
        return meridian, normal * math.cos(math.radians(self.lat_deg))

    def to_geodetic(self, p_enu) -> tuple[int, int, int]:
        """(lat 1e-7 deg, lon 1e-7 deg, alt mm AMSL) as GPS_RAW_INT carries them."""
        m, n = self._radii()
        lat = self.lat_deg + math.degrees(float(p_enu[1]) / m)
        lon = self.lon_deg + math.degrees(float(p_enu[0]) / n)
        return int(round(lat * 1e7)), int(round(lon * 1e7)), int(round((self.alt_m + float(p_enu[2])) * 1e3))

    def to_enu(self, lat_e7: int, lon_e7: int, alt_mm: int) -> np.ndarray:
        m, n = self._radii()
        north = math.radians(lat_e7 * 1e-7 - self.lat_deg) * m
        east = math.radians(lon_e7 * 1e-7 - self.lon_deg) * n
        return np.array([east, north, alt_mm * 1e-3 - self.alt_m])


# --- pressure: barometric altitude in air, depth in water ----------------------------------------

P_SURFACE_PA = 101325.0  # at the water surface
RHO_AIR_BARO = 1.225  # linearised ISA near the surface (0.1 % over the 5 m of a tank)
RHO_WATER_DEPTH = 1000.0  # fresh water (controllers.noise tank profile); ArduSub's default is 1000 too
G_PRESSURE = 9.80665


def baro_pressure_hpa(altitude_m: float) -> float:
    return (P_SURFACE_PA - RHO_AIR_BARO * G_PRESSURE * float(altitude_m)) / 100.0


def baro_altitude_m(press_hpa: float) -> float:
    return (P_SURFACE_PA - float(press_hpa) * 100.0) / (RHO_AIR_BARO * G_PRESSURE)


def depth_pressure_hpa(depth_m: float) -> float:
    return (P_SURFACE_PA + RHO_WATER_DEPTH * G_PRESSURE * float(depth_m)) / 100.0


def depth_m(press_hpa: float) -> float:
    return (float(press_hpa) * 100.0 - P_SURFACE_PA) / (RHO_WATER_DEPTH * G_PRESSURE)
