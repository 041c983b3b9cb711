"""Flight modes, as the SITL reports and accepts them (docs/mavlink.md, "Modes").

The HEARTBEAT says MAV_TYPE_QUADROTOR / MAV_AUTOPILOT_ARDUPILOTMEGA, so ground stations
(MAVProxy, QGroundControl, Mission Planner) and MAVSDK use ArduCopter's mode numbers
(pymavlink's COPTER_MODE_* enum). Four behaviours exist:

- hold: stop and hold position and heading: LOITER (the boot mode), POSHOLD, BRAKE;
- guided: follow SET_POSITION_TARGET_LOCAL_NED and MAV_CMD_NAV_TAKEOFF: GUIDED;
- rtl: surface if underwater, climb to RTL_ALT, fly home, hold there: RTL;
- land: descend (or rise) to the water surface, disarm there and float: LAND.

PX4 encodings are accepted only where they cannot be read as an ArduCopter number: a
custom_mode of main_mode << 16 | sub_mode << 24 (SET_MODE, or DO_SET_MODE's param2 when it is
above 255), or DO_SET_MODE with a PX4 sub mode in param3. OFFBOARD is GUIDED, POSCTL and
AUTO.LOITER are LOITER, AUTO.RTL is RTL, AUTO.LAND is LAND. Every other mode, ArduCopter's
AUTO (3) and STABILIZE (0) included, is refused (MAV_RESULT_DENIED): never read as another.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

HOLD = "hold"
GUIDED = "guided"
RTL = "rtl"
LAND = "land"

# ArduCopter custom_mode numbers (ArduCopter/mode.h, pymavlink COPTER_MODE)
COPTER_GUIDED = mavlink.COPTER_MODE_GUIDED
COPTER_LOITER = mavlink.COPTER_MODE_LOITER
COPTER_RTL = mavlink.COPTER_MODE_RTL
COPTER_LAND = mavlink.COPTER_MODE_LAND
COPTER_POSHOLD = mavlink.COPTER_MODE_POSHOLD
COPTER_BRAKE = mavlink.COPTER_MODE_BRAKE

_COPTER = {COPTER_GUIDED: GUIDED, COPTER_LOITER: HOLD, COPTER_POSHOLD: HOLD, COPTER_BRAKE: HOLD,
           COPTER_RTL: RTL, COPTER_LAND: LAND}
COPTER_NAMES = {COPTER_GUIDED: "GUIDED", COPTER_LOITER: "LOITER", COPTER_POSHOLD: "POSHOLD",
                COPTER_BRAKE: "BRAKE", COPTER_RTL: "RTL", COPTER_LAND: "LAND"}

# PX4 (px4_custom_mode.h; pymavlink has no enum for these)
PX4_MAIN_POSCTL = 3
PX4_MAIN_AUTO = 4
PX4_MAIN_OFFBOARD = 6
PX4_SUB_AUTO_LOITER = 3
PX4_SUB_AUTO_RTL = 5
PX4_SUB_AUTO_LAND = 6

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


@dataclass(frozen=True)
class ModeRequest:
    behaviour: str  # HOLD, GUIDED, RTL or LAND
    custom_mode: int  # the ArduCopter number to report


def _px4(main: int, sub: int) -> ModeRequest | None:
    if main == PX4_MAIN_OFFBOARD and sub == 0:
        return ModeRequest(GUIDED, COPTER_GUIDED)
    if main == PX4_MAIN_POSCTL and sub == 0:
        return ModeRequest(HOLD, COPTER_LOITER)
    if main == PX4_MAIN_AUTO:
        return {PX4_SUB_AUTO_LOITER: ModeRequest(HOLD, COPTER_LOITER), PX4_SUB_AUTO_RTL: ModeRequest(RTL, COPTER_RTL),
                PX4_SUB_AUTO_LAND: ModeRequest(LAND, COPTER_LAND)}.get(sub)
    return None


def decode_custom_mode(custom_mode: int) -> ModeRequest | None:
    """The behaviour an ArduCopter number or a PX4 (main << 16 | sub << 24) custom_mode asks
    for, or None (refuse)."""
    try:
        cm = int(custom_mode)
    except (TypeError, ValueError, OverflowError):
        return None
    if cm in _COPTER:
        return ModeRequest(_COPTER[cm], cm)
    if cm <= 0xFFFF or cm & 0xFFFF or cm > 0xFFFFFFFF:
        return None  # an ArduCopter number we do not fly, or no PX4 encoding
    return _px4((cm >> 16) & 0xFF, (cm >> 24) & 0xFF)


def decode_set_mode(base_mode, custom_mode, custom_sub_mode=0) -> ModeRequest | None:
    """SET_MODE (base_mode, custom_mode) or MAV_CMD_DO_SET_MODE (param1, param2, param3)."""
    try:
        base = int(base_mode)
        cm = int(custom_mode)
        sub = int(custom_sub_mode)
    except (TypeError, ValueError, OverflowError):
        return None
    if not base & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return None
    if sub != 0:
        # DO_SET_MODE from a PX4 client: param2 main mode, param3 sub mode (ArduCopter sends 0)
        return _px4(cm, sub) if 0 < cm <= 0xFF and 0 < sub <= 0xFF else None
    return decode_custom_mode(cm)
