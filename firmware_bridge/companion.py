"""The companion computer's side of the link: find the autopilot, command it (modes, arming,
message rates, parameters) with acknowledged retries, stream setpoints, and turn its telemetry
back into controllers.measurements messages for the EKF. Pure Python + numpy + pymavlink: no mujoco,
no torch, so it runs on a companion computer.

Works against this project's SITL, ArduPilot (GUIDED) and PX4 (OFFBOARD): the mode numbers
follow the HEARTBEAT's autopilot field.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from firmware_bridge import frames, modes, telemetry
from firmware_bridge.clock import Clock, SystemClock
from firmware_bridge.link import Link
from firmware_bridge.setpoints import LOCKSTEP_COMMAND

M = mavlink
MAV_FRAME_LOCAL_NED = M.MAV_FRAME_LOCAL_NED
MAV_FRAME_BODY_NED = M.MAV_FRAME_BODY_NED  # ArduPilot: heading-aligned, x forward, y right, z down
FORCE_DISARM_MAGIC = 21196
MASK_VELOCITY_YAW_RATE = 0x05C7
MASK_VELOCITY_YAW = 0x09C7
MASK_VELOCITY = 0x0DC7
ARM_RETRY_S = 5.0  # arming refused by a pre-arm check (MAV_RESULT_FAILED) is retried this long

_PX4_MODES = {"GUIDED": (modes.PX4_MAIN_OFFBOARD, 0), "OFFBOARD": (modes.PX4_MAIN_OFFBOARD, 0),
              "HOLD": (modes.PX4_MAIN_AUTO, modes.PX4_SUB_AUTO_LOITER),
              "LOITER": (modes.PX4_MAIN_AUTO, modes.PX4_SUB_AUTO_LOITER)}
_COPTER_MODES = {"GUIDED": modes.COPTER_GUIDED, "OFFBOARD": modes.COPTER_GUIDED, "LOITER": modes.COPTER_LOITER,
                 "HOLD": modes.COPTER_LOITER, "BRAKE": modes.COPTER_BRAKE, "POSHOLD": modes.COPTER_POSHOLD}


class LinkTimeout(TimeoutError):
    pass


class VehicleLink:
    """One autopilot seen from the companion. Call `poll()` often (or any wait_* helper)."""

    def __init__(
        self,
        url: str,
        source_system: int = 255,
        source_component: int = 191,  # MAV_COMP_ID_ONBOARD_COMPUTER
        clock: Clock | None = None,
        tlog_path=None,
        decoder: telemetry.DecoderConfig | None = None,
        heartbeat_hz: float = 1.0,
    ):
        self.clock = clock if clock is not None else SystemClock()
        self.link = Link(url, source_system, source_component, self.clock, tlog_path)
        self.mav = self.link.mav
        self.decoder = decoder if decoder is not None else telemetry.DecoderConfig()
        self.target_system = 0
        self.target_component = 0
        self.heartbeat = None
        self.heartbeat_wall = -math.inf
        self.vehicle_time_s = 0.0
        self.last: dict[str, object] = {}
        self.measurements: list = []
        self.ranges: tuple[np.ndarray, str, float] | None = None
        self.acks: deque = deque(maxlen=64)
        self.statustexts: deque = deque(maxlen=256)
        self.params: dict[str, float] = {}
        self.param_count = -1
        self.on_message: Callable | None = None
        self._hb_period = 1.0 / heartbeat_hz if heartbeat_hz > 0 else math.inf
        self._hb_sent = -math.inf

    # -- receiving -------------------------------------------------------------------------
    def poll(self, timeout_s: float = 0.0) -> list:
        now = self.clock.monotonic()
        if now - self._hb_sent >= self._hb_period:
            self._hb_sent = now
            self.mav.heartbeat_send(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        msgs = self.link.poll()
        if not msgs and timeout_s > 0:
            self.link.wait(timeout_s)
            msgs = self.link.poll()
        for m in msgs:
            self._process(m)
        return msgs

    def _from_vehicle(self, m) -> bool:
        return self.target_system == 0 or m.get_srcSystem() == self.target_system

    def _process(self, m) -> None:
        t = m.get_type()
        if t == "HEARTBEAT":
            if m.type in (M.MAV_TYPE_GCS, M.MAV_TYPE_ONBOARD_CONTROLLER) or m.autopilot == M.MAV_AUTOPILOT_INVALID:
                return  # another ground station or companion
            if self.target_system == 0:
                self.target_system, self.target_component = m.get_srcSystem(), m.get_srcComponent()
            if m.get_srcSystem() == self.target_system and m.get_srcComponent() == self.target_component:
                self.heartbeat = m
                self.heartbeat_wall = self.clock.monotonic()
            return
        if not self._from_vehicle(m):
            return
        self.last[t] = m
        tb = getattr(m, "time_boot_ms", None)
        if tb is not None and t != "SET_POSITION_TARGET_LOCAL_NED":
            self.vehicle_time_s = max(self.vehicle_time_s, tb * 1e-3)
        if t == "COMMAND_ACK":
            # an ACK names whom it answers (MAVLink 2); another client's is not ours
            if getattr(m, "target_system", 0) in (0, self.link.sysid) and \
                    getattr(m, "target_component", 0) in (0, self.link.compid):
                self.acks.append(m)
        elif t == "STATUSTEXT":
            self.statustexts.append((self.vehicle_time_s, m.severity, m.text))
        elif t == "PARAM_VALUE":
            self.params[m.param_id] = float(m.param_value)
            if 0 <= m.param_index < 65535:  # 65535: outside the list (_HASH_CHECK)
                self.param_count = int(m.param_count)
        elif t == "OBSTACLE_DISTANCE":
            r = telemetry.decode_ranges(m)
            if r is not None:
                self.ranges = (r[0], r[1], m.time_usec * 1e-6)
        else:
            meas = telemetry.decode_measurement(m, self.decoder)
            if meas is not None:
                self.measurements.append(meas)
        if self.on_message is not None:
            self.on_message(m)

    def drain_measurements(self) -> list:
        out, self.measurements = self.measurements, []
        return out

    def wait_for(self, predicate: Callable[[], bool], timeout_s: float, what: str = "condition") -> None:
        end = self.clock.monotonic() + timeout_s
        while not predicate():
            left = end - self.clock.monotonic()
            if left <= 0:
                raise LinkTimeout(f"timed out after {timeout_s:g} s waiting for {what}")
            self.poll(min(left, 0.05))

    def wait_heartbeat(self, timeout_s: float = 10.0) -> None:
        self.wait_for(lambda: self.heartbeat is not None, timeout_s, "the autopilot's HEARTBEAT")

    def link_age_s(self) -> float:
        """Wall seconds since the autopilot's last heartbeat."""
        return self.clock.monotonic() - self.heartbeat_wall

    @property
    def armed(self) -> bool:
        return bool(self.heartbeat is not None and self.heartbeat.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def custom_mode(self) -> int:
        return int(self.heartbeat.custom_mode) if self.heartbeat is not None else -1

    @property
    def px4(self) -> bool:
        return self.heartbeat is not None and self.heartbeat.autopilot == M.MAV_AUTOPILOT_PX4

    # -- commands --------------------------------------------------------------------------
    def command(self, cmd: int, *params: float, timeout_s: float = 1.0, retries: int = 3) -> int:
        """COMMAND_LONG with the protocol's retries (confirmation counts up); the MAV_RESULT."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        for attempt in range(retries + 1):
            self.acks.clear()
            self.mav.command_long_send(self.target_system, self.target_component, cmd, attempt, *p[:7])
            end = self.clock.monotonic() + timeout_s
            while self.clock.monotonic() < end:
                self.poll(0.02)
                for a in self.acks:
                    if a.command == cmd:
                        return int(a.result)
        raise LinkTimeout(f"no COMMAND_ACK for command {cmd} after {retries + 1} tries")

    def set_mode(self, name: str, timeout_s: float = 1.0) -> int:
        name = name.upper()
        if self.px4:
            if name not in _PX4_MODES:
                raise ValueError(f"mode {name!r} unknown for PX4")
            main, sub = _PX4_MODES[name]
            return self.command(M.MAV_CMD_DO_SET_MODE, modes.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub,
                                timeout_s=timeout_s)
        if name not in _COPTER_MODES:
            raise ValueError(f"mode {name!r} unknown (use {', '.join(_COPTER_MODES)})")
        return self.command(M.MAV_CMD_DO_SET_MODE, modes.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, _COPTER_MODES[name],
                            timeout_s=timeout_s)

    def arm(self, retry_s: float = ARM_RETRY_S) -> int:
        """Arm; a refusal by a pre-arm check (MAV_RESULT_FAILED: no fix yet) is retried for
        retry_s of wall time, as a pilot waits for the checks to pass."""
        end = self.clock.monotonic() + retry_s
        while True:
            res = self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if res != M.MAV_RESULT_FAILED or self.clock.monotonic() >= end:
                return res
            self.poll(0.2)

    def disarm(self, force: bool = False) -> int:
        return self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, FORCE_DISARM_MAGIC if force else 0)

    def set_message_interval(self, msg_id: int, hz: float) -> int:
        interval = -1 if hz < 0 else 0 if hz == 0 else 1e6 / hz
        return self.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval)

    def request_message(self, msg_id: int) -> int:
        return self.command(M.MAV_CMD_REQUEST_MESSAGE, msg_id)

    def enable_lockstep(self, on: bool = True) -> int:
        """Opt in to (or out of) the SITL's lockstep (firmware_bridge/sitl/lockstep.py): from
        then on the time_boot_ms of this link's setpoints is a lockstep stamp. MAV_RESULT_ACCEPTED
        where the autopilot locksteps; any other answer (a real vehicle: UNSUPPORTED) means it
        does not, and the stamps are ignored there."""
        return self.command(LOCKSTEP_COMMAND, 1.0 if on else 0.0)

    def fetch_params(self, timeout_s: float = 10.0) -> dict[str, float]:
        self.params.clear()
        self.param_count = -1
        self.mav.param_request_list_send(self.target_system, self.target_component)
        self.wait_for(lambda: self.param_count >= 0 and len(self.params) >= self.param_count, timeout_s,
                      "the parameter list")
        return dict(self.params)

    def param_set(self, name: str, value: float, timeout_s: float = 1.0, retries: int = 3) -> float:
        """PARAM_SET; returns the value the autopilot echoes (the old one if it refused)."""
        for _ in range(retries + 1):
            self.params.pop(name, None)
            self.mav.param_set_send(self.target_system, self.target_component, name.encode(), float(value),
                                    M.MAV_PARAM_TYPE_REAL32)
            try:
                self.wait_for(lambda: name in self.params, timeout_s, f"PARAM_VALUE {name}")
                return self.params[name]
            except LinkTimeout:
                continue
        raise LinkTimeout(f"no PARAM_VALUE for {name}")

    def param_get(self, name: str, timeout_s: float = 1.0) -> float:
        self.params.pop(name, None)
        self.mav.param_request_read_send(self.target_system, self.target_component, name.encode(), -1)
        self.wait_for(lambda: name in self.params, timeout_s, f"PARAM_VALUE {name}")
        return self.params[name]

    # -- setpoints -------------------------------------------------------------------------
    def send_velocity(
        self,
        velocity,
        yaw_rate: float | None = None,
        yaw: float | None = None,
        frame: int = MAV_FRAME_LOCAL_NED,
        stamp_s: float | None = None,
    ) -> None:
        """SET_POSITION_TARGET_LOCAL_NED with a velocity (in `frame`: NED or heading-aligned
        FRD) and a yaw rate (rad/s, clockwise) or a yaw (rad, from north), stamped with the
        vehicle time it answers (lockstep) or 0."""
        v = [float(x) for x in velocity]
        if yaw is not None:
            mask, y, r = MASK_VELOCITY_YAW, float(yaw), 0.0
        elif yaw_rate is not None:
            mask, y, r = MASK_VELOCITY_YAW_RATE, 0.0, float(yaw_rate)
        else:
            mask, y, r = MASK_VELOCITY, 0.0, 0.0
        stamp = int(round(stamp_s * 1e3)) if stamp_s is not None else 0
        self.mav.set_position_target_local_ned_send(stamp & 0xFFFFFFFF, self.target_system, self.target_component,
                                                    frame, mask, 0.0, 0.0, 0.0, v[0], v[1], v[2], 0.0, 0.0, 0.0,
                                                    y, r)

    def send_body_velocity(self, forward_mps: float, left_mps: float, up_mps: float,
                           yaw_change_rad: float | None = None, yaw_rate_radps: float | None = None,
                           stamp_s: float | None = None) -> None:
        """A velocity in the heading-aligned body frame (FLU: forward, left, up, m/s) and either
        a yaw change relative to the current heading (rad, counter-clockwise seen from above)
        or a yaw rate (rad/s, counter-clockwise), or neither (heading held). stamp_s: the
        vehicle time this setpoint answers (lockstep), None for none. The NED/FRD encoding
        (MAV_FRAME_BODY_NED) stays here."""
        v_frd = frames.flu_to_frd((forward_mps, left_mps, up_mps))
        if yaw_change_rad is not None:
            self.send_velocity(v_frd, yaw=-float(yaw_change_rad), frame=MAV_FRAME_BODY_NED, stamp_s=stamp_s)
        elif yaw_rate_radps is not None:
            self.send_velocity(v_frd, yaw_rate=-float(yaw_rate_radps), frame=MAV_FRAME_BODY_NED, stamp_s=stamp_s)
        else:
            self.send_velocity(v_frd, frame=MAV_FRAME_BODY_NED, stamp_s=stamp_s)

    def position_enu_m(self) -> np.ndarray | None:
        """The autopilot's own position estimate (LOCAL_POSITION_NED) in world ENU (m), or None."""
        m = self.last.get("LOCAL_POSITION_NED")
        return None if m is None else frames.ned_to_enu((m.x, m.y, m.z))

    def position_time_s(self) -> float | None:
        """The vehicle time (s) of the last LOCAL_POSITION_NED, or None."""
        m = self.last.get("LOCAL_POSITION_NED")
        return None if m is None else m.time_boot_ms * 1e-3

    def close(self) -> None:
        self.link.close()
