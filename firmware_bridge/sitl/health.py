"""The SITL's health checks: what SYS_STATUS reports, what arming needs, and EXTENDED_SYS_STATE's
landed state (docs/mavlink.md, "Identity, modes, arming" and "Telemetry"). Pure functions of
what the sensors last said and the vehicle's state.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from firmware_bridge import modes
from firmware_bridge.sitl.sensors import SensorBuffer

M = mavlink
PREARM_FIX_AGE_S = 1.5  # a position fix (air positioning or USBL) this recent
PREARM_IMU_AGE_S = 0.1  # an IMU sample and an attitude this recent
PRESSURE_AGE_S = 1.0  # a barometer or depth reading this recent
BATTERY_MIN = 0.1  # fraction remaining

# SYS_STATUS onboard_control_sensors_present and _enabled
SENSORS = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | M.MAV_SYS_STATUS_SENSOR_GPS
           | M.MAV_SYS_STATUS_SENSOR_LASER_POSITION | M.MAV_SYS_STATUS_AHRS | M.MAV_SYS_STATUS_SENSOR_BATTERY
           | M.MAV_SYS_STATUS_PREARM_CHECK)
_BITS = (("imu", M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL),
         ("attitude", M.MAV_SYS_STATUS_AHRS), ("pressure", M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE),
         ("position_fix", M.MAV_SYS_STATUS_SENSOR_GPS), ("battery", M.MAV_SYS_STATUS_SENSOR_BATTERY),
         ("prearm", M.MAV_SYS_STATUS_PREARM_CHECK))
_PREARM_TEXT = (("position_fix", "no position fix"), ("imu", "no IMU data"),
                ("attitude", "attitude not healthy"), ("battery", "battery low"))


def health(t_s: float, sensors: SensorBuffer, battery_remaining: float, controller_ok: bool) -> dict[str, bool]:
    """The checks at vehicle time t_s: imu, attitude (and the controller never refused its
    inputs), pressure, position_fix, battery, and prearm (all of imu, attitude, fix, battery)."""
    s = sensors
    h = {
        "imu": t_s - s.imu_t <= PREARM_IMU_AGE_S,
        "attitude": t_s - s.att_t <= PREARM_IMU_AGE_S and controller_ok,
        "pressure": t_s - s.pressure_t <= PRESSURE_AGE_S,
        "position_fix": s.fix_age_s(t_s) <= PREARM_FIX_AGE_S,
        "battery": battery_remaining > BATTERY_MIN,
    }
    h["prearm"] = h["imu"] and h["attitude"] and h["position_fix"] and h["battery"]
    return h


def health_bits(h: dict[str, bool]) -> int:
    """SYS_STATUS onboard_control_sensors_health (the laser position bit is always healthy)."""
    bits = M.MAV_SYS_STATUS_SENSOR_LASER_POSITION
    for name, bit in _BITS:
        if h[name]:
            bits |= bit
    return bits


def prearm_failure(h: dict[str, bool], behaviour: str, mode_name: str) -> str | None:
    """Why arming is refused (the text after "PreArm: "), or None."""
    if behaviour in (modes.RTL, modes.LAND):
        return f"mode {mode_name} not armable"
    for name, text in _PREARM_TEXT:
        if not h[name]:
            return text
    return None


def landed_state(armed: bool, behaviour: str, on_water: bool, taking_off: bool) -> int:
    """EXTENDED_SYS_STATE.landed_state."""
    if not armed:
        return M.MAV_LANDED_STATE_ON_GROUND
    if behaviour == modes.LAND:
        return M.MAV_LANDED_STATE_ON_GROUND if on_water else M.MAV_LANDED_STATE_LANDING
    if taking_off and behaviour == modes.GUIDED:
        return M.MAV_LANDED_STATE_TAKEOFF
    return M.MAV_LANDED_STATE_IN_AIR
