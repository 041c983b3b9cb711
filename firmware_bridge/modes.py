"""Flight modes, as the SITL reports and accepts them.

The HEARTBEAT says MAV_TYPE_QUADROTOR / MAV_AUTOPILOT_ARDUPILOTMEGA, so ground stations
(MAVProxy, QGroundControl, Mission Planner) use ArduCopter's mode numbers and names. Two
behaviours exist:

- hold: stop and hold position and heading (ArduCopter LOITER; POSHOLD and BRAKE are accepted
  as synonyms and reported as set). The vehicle boots in LOITER.
- guided: follow SET_POSITION_TARGET_LOCAL_NED (ArduCopter GUIDED).

PX4 clients encode custom_mode as main_mode << 16 | sub_mode << 24; OFFBOARD (main 6) is
accepted as a synonym for GUIDED and POSCTL (main 3) / AUTO.LOITER (main 4, sub 3) for hold.
Every other mode is refused (MAV_RESULT_DENIED).
"""

from __future__ import annotations

from dataclasses import dataclass

HOLD = "hold"
GUIDED = "guided"

# ArduCopter custom_mode numbers (ArduCopter/mode.h)
COPTER_STABILIZE = 0
COPTER_GUIDED = 4
COPTER_LOITER = 5
COPTER_POSHOLD = 16
COPTER_BRAKE = 17

_COPTER = {COPTER_GUIDED: GUIDED, COPTER_LOITER: HOLD, COPTER_POSHOLD: HOLD, COPTER_BRAKE: HOLD}
COPTER_NAMES = {COPTER_GUIDED: "GUIDED", COPTER_LOITER: "LOITER", COPTER_POSHOLD: "POSHOLD",
                COPTER_BRAKE: "BRAKE"}

# PX4 (px4_custom_mode.h)
PX4_MAIN_POSCTL = 3
PX4_MAIN_AUTO = 4
PX4_MAIN_OFFBOARD = 6
PX4_SUB_AUTO_LOITER = 3

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1


@dataclass(frozen=True)
class ModeRequest:
    behaviour: str  # HOLD or GUIDED
    custom_mode: int  # the ArduCopter number to report


def decode_custom_mode(custom_mode: int) -> ModeRequest | None:
    """The behaviour an ArduCopter or PX4 custom_mode asks for, or None (refuse)."""
    try:
        cm = int(custom_mode)
    except (TypeError, ValueError, OverflowError):
        return None
    if cm in _COPTER:
        return ModeRequest(_COPTER[cm], cm)
    main, sub = (cm >> 16) & 0xFF, (cm >> 24) & 0xFF
    if cm & 0xFFFF or main == 0:
        return None
    if main == PX4_MAIN_OFFBOARD:
        return ModeRequest(GUIDED, COPTER_GUIDED)
    if main == PX4_MAIN_POSCTL or (main == PX4_MAIN_AUTO and sub == PX4_SUB_AUTO_LOITER):
        return ModeRequest(HOLD, COPTER_LOITER)
    return None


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
    if 0 < sub <= 0xFF and 0 < cm <= 0xFF:
        # MAV_CMD_DO_SET_MODE from a PX4 client: param2 main mode, param3 sub mode
        # (ArduCopter leaves param3 at 0)
        cm = (cm << 16) | (sub << 24)
    elif sub == 0 and cm in (PX4_MAIN_POSCTL, PX4_MAIN_OFFBOARD):
        cm = cm << 16  # PX4 main mode without a sub mode (3 and 6 are no hold/guided in Copter)
    return decode_custom_mode(cm)
