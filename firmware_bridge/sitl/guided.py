"""The GUIDED adapter (docs/mavlink.md, "GUIDED setpoints" and the RTL/LAND rows): turns what the
vehicle follows (a SET_POSITION_TARGET_LOCAL_NED target, a NAV_TAKEOFF climb, RTL, LAND, a hold)
into the VelocitySetpoint the controller flies, with the guidance laws of controllers/guided.py
(docs/design.md: control laws live in controllers/, not in the MAVLink glue).

Pure: `limits`, `mode_velocity` (RTL, LAND, hold), `target_setpoint` (a GUIDED target),
`reached_water` (LAND's end). The rest reads and updates the SitlAutopilot `ap`: the setpoint
failsafe, takeoff completion, and LAND on the water.
"""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from controllers import guided as laws
from controllers.types import VelocitySetpoint
from firmware_bridge import modes
from firmware_bridge.params import BridgeParams
from firmware_bridge.setpoints import GuidedTarget, Limits, decode_local_ned
from firmware_bridge.sitl import commands

M = mavlink
TAKEOFF_DONE_M = 0.2  # within this of the takeoff altitude: TAKEOFF ends (landed_state IN_AIR)


# -- pure --------------------------------------------------------------------------------------
def limits(b: BridgeParams) -> Limits:
    return Limits(b.max_speed_xy_mps, b.max_speed_z_mps, b.max_yaw_rate_radps)


def target_setpoint(tgt: GuidedTarget | None, pos, b: BridgeParams) -> VelocitySetpoint:
    """What a GUIDED target (None: hold) asks of the controller at position pos."""
    if tgt is None:
        return VelocitySetpoint(np.zeros(3))
    if tgt.position_m is not None:
        v = laws.position_velocity(tgt.position_m, pos, b.position_p_gain_ps, b.max_speed_xy_mps,
                                   b.max_speed_z_mps, tgt.velocity_mps)
    else:
        v = tgt.velocity_mps.copy()
    if tgt.yaw_rad is not None:
        return VelocitySetpoint(v, yaw_rad=float(tgt.yaw_rad))
    if tgt.yaw_rate_radps is not None:
        return VelocitySetpoint(v, yaw_rate_radps=float(tgt.yaw_rate_radps))
    return VelocitySetpoint(v)


def mode_velocity(behaviour: str, pos, home, anchor, water_z: float, on_water: bool, b: BridgeParams) -> np.ndarray:
    """The velocity of the autonomous modes: RTL (climb to anchor[2], then home at that height),
    LAND (toward the water surface holding anchor's x-y; on the water, the hull held at the
    waterline) and hold (zero)."""
    if behaviour == modes.RTL:
        v, _ = laws.return_velocity(pos, home[:2], anchor[2], b.position_p_gain_ps, b.max_speed_xy_mps,
                                    b.max_speed_z_mps)
        return v
    if behaviour == modes.LAND and on_water:
        return laws.position_velocity((*anchor[:2], water_z), pos, b.position_p_gain_ps, b.max_speed_xy_mps,
                                      b.land_speed_mps)
    if behaviour == modes.LAND:
        return laws.land_velocity(pos, anchor[:2], water_z, b.land_speed_mps, b.position_p_gain_ps,
                                  b.max_speed_xy_mps)
    return np.zeros(3)


def reached_water(submerged_fraction: float, from_air: bool) -> bool:
    """LAND's end: half the hull in when coming from the air, the hull breaking the surface
    when coming from under water."""
    return submerged_fraction >= 0.5 if from_air else submerged_fraction <= 0.99


# -- on the autopilot --------------------------------------------------------------------------
def handle_set_position_target(ap, msg) -> None:
    """SET_POSITION_TARGET_LOCAL_NED: accepted only armed in GUIDED (as ArduPilot ignores it
    otherwise); a valid one replaces the target, ends a failsafe and may be a lockstep stamp."""
    if not ap.for_us(msg.target_system, msg.target_component):
        ap.stats.foreign += 1
        return
    if not ap.guided_armed():
        ap.stats.rejected += 1
        return
    yaw = ap.yaw()
    # a body-frame yaw is relative to the yaw target (ArduPilot's relative yaw; the env's
    # yaw change does the same): a turn not finished within the last step is carried on
    tgt, reason = decode_local_ned(msg, ap.sim.d.qpos[0:3].copy(), yaw, limits(ap.params.bridge),
                                   yaw_base_rad=ap.controller.yaw_base_rad(yaw))
    if tgt is None:
        ap.stats.rejected += 1
        return
    ap.stats.setpoints += 1
    ap.stats.clamped += int(tgt.clamped)
    ap.target = tgt
    ap.target_t_s = ap.t
    ap.target_new = True
    ap.takeoff_z = None
    if ap.failsafe:
        ap.failsafe = False
        ap.statustext(M.MAV_SEVERITY_INFO, "GUIDED: setpoints resumed")
    ls = ap.lockstep
    before = ls.future_stamps
    ls.on_setpoint((msg.get_srcSystem(), msg.get_srcComponent()), tgt.stamp_ms, ap.t, ap.clock.monotonic())
    ap.stats.lockstep_future_stamps += ls.future_stamps - before


def _guided(ap) -> VelocitySetpoint:
    b = ap.params.bridge
    tgt = ap.target
    if tgt is not None and tgt.is_velocity and ap.t - ap.target_t_s > b.setpoint_timeout_s + 1e-9:
        if not ap.failsafe:  # the setpoint timeout: stop and hold, as ArduCopter's GUIDED does
            ap.failsafe = True
            ap.stats.failsafes += 1
            ap.statustext(M.MAV_SEVERITY_WARNING, f"GUIDED: no setpoint for {b.setpoint_timeout_s:g} s, hold")
        tgt = None
    pos = ap.sim.d.qpos[0:3]
    sp = target_setpoint(tgt, pos, b)
    if tgt is not None and tgt.position_m is not None and ap.takeoff_z is not None \
            and abs(pos[2] - ap.takeoff_z) < TAKEOFF_DONE_M:
        ap.takeoff_z = None
        ap.statustext(M.MAV_SEVERITY_INFO, f"Takeoff complete at {pos[2] - ap.home[2]:.2f} m")
    return sp


def update_setpoint(ap) -> None:
    """The setpoint of this tick, armed: GUIDED's target, or the autonomous mode's velocity."""
    if not ap.armed:
        return
    if ap.behaviour == modes.GUIDED:
        sp = _guided(ap)
    else:
        sp = VelocitySetpoint(mode_velocity(ap.behaviour, ap.sim.d.qpos[0:3], ap.home, ap.mode_anchor, ap.water_z,
                                            ap.on_water, ap.params.bridge))
    if not np.isfinite(sp.velocity_mps).all():  # cannot happen; the last line of defence
        sp = VelocitySetpoint(np.zeros(3))
    ap.setpoint = sp


def check_landed(ap) -> None:
    """LAND ends on the water (reached_water). A positively buoyant vehicle then stops its
    rotors and floats; one trimmed heavy (it would sink unpowered) stays armed and holds its
    hull at the waterline (landed_state ON_GROUND: landed on the water)."""
    if not (ap.armed and ap.behaviour == modes.LAND) or ap.on_water:
        return
    if reached_water(ap.sim.submerged_fraction, ap.land_from_air):
        if ap.sim.p.net_buoyancy_n > 0:
            commands.disarm(ap)
            ap.statustext(M.MAV_SEVERITY_INFO, "LAND: on the water surface, disarmed, floating")
        else:
            ap.on_water = True
            ap.statustext(M.MAV_SEVERITY_INFO, "LAND: on the water surface, holding (heavy trim)")
