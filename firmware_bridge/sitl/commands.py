"""The SITL's commands (docs/mavlink.md, "Identity, modes, arming"): COMMAND_LONG / COMMAND_INT
dispatch and the state changes they make (arming with the pre-arm checks, modes, NAV_TAKEOFF,
NAV_LAND, NAV_RETURN_TO_LAUNCH, the lockstep opt-in), message intervals and requests, SET_MODE,
and the small requests ground stations make (MISSION_REQUEST_LIST, TIMESYNC).

Every command addressed to us gets a COMMAND_ACK to its sender; replies that follow the ACK
(MESSAGE_INTERVAL, a requested message) come after it, in the protocol's order. Handlers are
`handle_*(ap, msg)` with `ap` the SitlAutopilot; the decisions that need no vehicle are pure
functions (command_params, interval_ticks).
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from controllers.types import VelocitySetpoint
from firmware_bridge import modes
from firmware_bridge.setpoints import GuidedTarget
from firmware_bridge.sitl import health, streams
from firmware_bridge.sitl.lockstep import LOCKSTEP_COMMAND
from firmware_bridge.sitl.streams import DEFAULT_RATES_HZ

M = mavlink
FORCE_DISARM_MAGIC = 21196  # param2 of ARM_DISARM that forces it (ArduPilot's and PX4's)
TAKEOFF_TOP_MARGIN_M = 0.3  # a takeoff altitude must stay this far below the tank top


# -- pure --------------------------------------------------------------------------------------
def command_params(msg) -> list[float]:
    """The seven parameters of a COMMAND_LONG or COMMAND_INT (x, y of the latter as numbers)."""
    if msg.get_type() == "COMMAND_INT":
        p = [msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z]
    else:
        p = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
    return [float(v) for v in p]


def interval_ticks(interval_us: float, default_hz: float, dt_s: float) -> int | None:
    """SET_MESSAGE_INTERVAL's interval as ticks (0 = off), or None when it is not a valid one:
    -1 off, 0 the default rate, else microseconds (rounded to whole ticks, at least one)."""
    if interval_us == -1:
        return 0
    if interval_us == 0:
        return streams.ticks_of_hz(default_hz, dt_s)
    if 0 < interval_us <= 1e9:
        return streams.ticks_of_us(interval_us, dt_s)
    return None


# -- receiving ---------------------------------------------------------------------------------
def handle_command(ap, msg) -> None:
    if not ap.for_us(msg.target_system, msg.target_component):
        ap.stats.foreign += 1
        return
    ap.stats.commands += 1
    cmd = int(msg.command)
    p = command_params(msg)
    src = msg.get_srcSystem(), msg.get_srcComponent()
    result = execute(ap, cmd, p, src)
    if result != M.MAV_RESULT_ACCEPTED:
        ap.stats.rejected += 1
    ap.mav.command_ack_send(cmd & 0xFFFF, result, 0, 0, src[0], src[1])
    if result == M.MAV_RESULT_ACCEPTED:
        after_command(ap, cmd, p)


def execute(ap, cmd: int, p: list[float], src: tuple[int, int]) -> int:
    """Carry out one command; its MAV_RESULT."""
    if cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
        return _arm_disarm(ap, p)
    if cmd == M.MAV_CMD_DO_SET_MODE:
        if not all(math.isfinite(v) for v in p[:3]):
            return M.MAV_RESULT_DENIED
        req = modes.decode_set_mode(p[0], p[1], p[2]) if max(abs(v) for v in p[:3]) < 2**32 else None
        if req is None:
            return M.MAV_RESULT_DENIED
        set_behaviour(ap, req)
        return M.MAV_RESULT_ACCEPTED
    if cmd == M.MAV_CMD_NAV_TAKEOFF:
        return takeoff(ap, p[6])
    if cmd == M.MAV_CMD_NAV_LAND:
        set_behaviour(ap, modes.ModeRequest(modes.LAND, modes.COPTER_LAND))
        return M.MAV_RESULT_ACCEPTED
    if cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        set_behaviour(ap, modes.ModeRequest(modes.RTL, modes.COPTER_RTL))
        return M.MAV_RESULT_ACCEPTED
    if cmd == LOCKSTEP_COMMAND:
        if p[0] not in (0.0, 1.0):
            return M.MAV_RESULT_DENIED
        return M.MAV_RESULT_ACCEPTED if ap.lockstep.opt_in(src, p[0] == 1.0) else M.MAV_RESULT_DENIED
    if cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL:
        mid, interval = p[0], p[1]
        if not (math.isfinite(mid) and math.isfinite(interval)) or int(mid) != mid:
            return M.MAV_RESULT_DENIED
        mid = int(mid)
        if mid not in DEFAULT_RATES_HZ:
            return M.MAV_RESULT_UNSUPPORTED
        n = interval_ticks(interval, DEFAULT_RATES_HZ[mid], ap.dt)
        if n is None:
            return M.MAV_RESULT_DENIED
        ap.intervals[mid] = n
        return M.MAV_RESULT_ACCEPTED
    if cmd == M.MAV_CMD_GET_MESSAGE_INTERVAL:
        if not math.isfinite(p[0]) or int(p[0]) not in DEFAULT_RATES_HZ:
            return M.MAV_RESULT_UNSUPPORTED if math.isfinite(p[0]) else M.MAV_RESULT_DENIED
        return M.MAV_RESULT_ACCEPTED
    if cmd == M.MAV_CMD_REQUEST_MESSAGE:
        if not math.isfinite(p[0]) or p[0] != int(p[0]):
            return M.MAV_RESULT_DENIED
        mid = int(p[0])
        return M.MAV_RESULT_ACCEPTED if mid in DEFAULT_RATES_HZ or mid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION \
            else M.MAV_RESULT_UNSUPPORTED
    if cmd == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        return M.MAV_RESULT_ACCEPTED
    return M.MAV_RESULT_UNSUPPORTED


def after_command(ap, cmd: int, p: list[float]) -> None:
    """Replies that follow the ACK (the protocol's order)."""
    if cmd == M.MAV_CMD_GET_MESSAGE_INTERVAL:
        mid = int(p[0])
        n = ap.intervals[mid]
        ap.mav.message_interval_send(mid, int(round(n * ap.dt * 1e6)) if n else -1)
    elif cmd == M.MAV_CMD_REQUEST_MESSAGE:
        mid = int(p[0])
        if mid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            streams.send_autopilot_version(ap)
        else:
            streams.send_stream(ap, mid, forced=True)
    elif cmd == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        streams.send_autopilot_version(ap)


def handle_set_mode(ap, msg) -> None:
    """SET_MODE, answered with a COMMAND_ACK for MAV_CMD_DO_SET_MODE as ArduPilot does."""
    if not ap.for_us(msg.target_system):
        ap.stats.foreign += 1
        return
    req = modes.decode_set_mode(msg.base_mode, msg.custom_mode, 0)
    src = msg.get_srcSystem(), msg.get_srcComponent()
    if req is None:
        ap.stats.rejected += 1
        ap.mav.command_ack_send(M.MAV_CMD_DO_SET_MODE, M.MAV_RESULT_DENIED, 0, 0, src[0], src[1])
        return
    set_behaviour(ap, req)
    ap.mav.command_ack_send(M.MAV_CMD_DO_SET_MODE, M.MAV_RESULT_ACCEPTED, 0, 0, src[0], src[1])


def handle_mission_request_list(ap, msg) -> None:
    """An empty mission (fence, rally), so ground stations stop asking."""
    if not ap.for_us(msg.target_system, msg.target_component):
        ap.stats.foreign += 1
        return
    mtype = int(getattr(msg, "mission_type", 0))
    if mtype not in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY):
        ap.stats.rejected += 1
        return
    src = msg.get_srcSystem(), msg.get_srcComponent()
    ap.mav.mission_count_send(src[0], src[1], 0, mtype)


def handle_timesync(ap, msg) -> None:
    if int(msg.tc1) == 0:
        ap.mav.timesync_send(int(ap.t * 1e9), int(msg.ts1))


# -- the state changes -------------------------------------------------------------------------
def _arm_disarm(ap, p: list[float]) -> int:
    if p[0] == 1.0:
        why = None if p[1] == FORCE_DISARM_MAGIC or ap.armed else \
            health.prearm_failure(ap.health(), ap.behaviour, ap.mode_name)
        if why is not None:
            ap.statustext(M.MAV_SEVERITY_CRITICAL, f"PreArm: {why}")
            return M.MAV_RESULT_FAILED
        arm(ap)
        return M.MAV_RESULT_ACCEPTED
    if p[0] == 0.0:
        if ap.armed and ap.airborne() and p[1] != FORCE_DISARM_MAGIC:
            ap.statustext(M.MAV_SEVERITY_WARNING, "Disarm refused: airborne (force: 21196)")
            return M.MAV_RESULT_DENIED
        disarm(ap)
        return M.MAV_RESULT_ACCEPTED
    return M.MAV_RESULT_DENIED


def arm(ap) -> None:
    if ap.armed:
        return
    ap.armed = True
    if not ap.ever_armed:
        ap.ever_armed = True
        ap.sim.freeze(False)  # the spawn hold ends at the first arming
    ap.controller.reset()
    ap.target = None
    ap.takeoff_z = None
    ap.failsafe = False
    ap.setpoint = VelocitySetpoint(np.zeros(3))
    if ap.behaviour == modes.GUIDED:
        _engage_lockstep(ap)
    ap.statustext(M.MAV_SEVERITY_INFO, "Arming motors")


def _engage_lockstep(ap) -> None:
    """Armed in GUIDED: lockstep waits here for the client's first stamp. The snapshot of this
    instant goes out now, before the command's ACK, so a companion that answers as soon as the
    ACK comes has this instant's ranges (not the 5 Hz stream's older ones)."""
    ap.lockstep.engage(ap.t, ap.clock.monotonic())
    if ap.lockstep.client is not None:
        streams.send_snapshot(ap)


def disarm(ap) -> None:
    if not ap.armed:
        return
    ap.armed = False
    ap.sim.set_controller(None)
    ap.sim.set_rotor_command(np.zeros(4))
    ap.target = None
    ap.takeoff_z = None
    ap.statustext(M.MAV_SEVERITY_INFO, "Disarming motors")


def set_behaviour(ap, req: modes.ModeRequest) -> None:
    changed = req.custom_mode != ap.custom_mode
    ap.behaviour, ap.custom_mode = req.behaviour, req.custom_mode
    if changed:
        ap.target = None
        ap.takeoff_z = None
        ap.failsafe = False
        ap.lockstep.release()
        pos = ap.sim.d.qpos[0:3].copy()
        ap.mode_anchor = pos  # RTL: the return altitude in [2]; LAND: the x-y it holds
        if ap.behaviour == modes.RTL:  # return at RTL_ALT above home, or higher if already higher
            ap.mode_anchor[2] = max(ap.home[2] + ap.params.bridge.rtl_altitude_m, float(pos[2]))
        ap.land_from_air = bool(pos[2] >= ap.water_z)
        ap.on_water = False
        if ap.guided_armed():
            _engage_lockstep(ap)
        ap.statustext(M.MAV_SEVERITY_INFO, f"Mode {ap.mode_name}")


def takeoff(ap, altitude_m: float) -> int:
    """NAV_TAKEOFF: armed in GUIDED, climb to altitude_m above home and hold there."""
    if not ap.guided_armed():
        ap.statustext(M.MAV_SEVERITY_WARNING, "Takeoff refused: arm in GUIDED first")
        return M.MAV_RESULT_FAILED
    z = ap.home[2] + altitude_m
    top = getattr(getattr(getattr(ap.sim, "scenario", None), "tank", None), "top_z", math.inf)
    if not (math.isfinite(altitude_m) and altitude_m > 0 and z <= top - TAKEOFF_TOP_MARGIN_M):
        ap.statustext(M.MAV_SEVERITY_WARNING, f"Takeoff refused: altitude {altitude_m:g} m")
        return M.MAV_RESULT_DENIED
    pos = ap.sim.d.qpos[0:3]
    ap.target = GuidedTarget(None, np.array([pos[0], pos[1], z]), None, None, 0, False)
    ap.target_t_s = ap.t
    ap.takeoff_z = z
    ap.failsafe = False
    ap.statustext(M.MAV_SEVERITY_INFO, f"Takeoff to {altitude_m:.2f} m")
    return M.MAV_RESULT_ACCEPTED
