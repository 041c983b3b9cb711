"""The simulated HUAUV as a MAVLink autopilot: the MuJoCo sim and the geometric controller behind
a MAVLink 2 endpoint that speaks like ArduCopter (and accepts PX4's OFFBOARD).

One loop, one thread, one control tick per iteration (100 Hz sim time):

    service the link until the tick's wall deadline (K x real time) -> pick the setpoint (mode,
    guided target, failsafe) -> sim.step(one tick) with the controller as the inner-loop hook ->
    collect sensor messages -> send the telemetry that is due

Behaviour (docs/mavlink.md has the full table):
- Spawn hold: until first armed the vehicle is held at the task's start pose (sim.freeze), as
  the paper's Gazebo world spawns it; disarmed after that, the rotors stop and physics acts.
- Arm/disarm by MAV_CMD_COMPONENT_ARM_DISARM. Disarming while airborne (not in water, no
  contact) needs the force value 21196 in param2, as ArduPilot and PX4 require.
- Modes: LOITER (hold; boot mode) and GUIDED; see firmware_bridge.modes.
- GUIDED follows SET_POSITION_TARGET_LOCAL_NED (firmware_bridge.setpoints). A velocity target
  older than GUID_TIMEOUT (3 s) of vehicle time stops the vehicle and holds, as ArduPilot does;
  the next setpoint resumes.
- Lockstep (with --speedup K != 1), while armed in GUIDED: a setpoint that carries
  time_boot_ms = the vehicle time it answers lets the sim run at most `lockstep_period_s` of
  vehicle time past that stamp, and the sim waits there for the next one; on becoming armed in
  GUIDED it waits for the first. Where it waits it sends HEARTBEAT, OBSTACLE_DISTANCE,
  DISTANCE_SENSOR and LOCAL_POSITION_NED of that instant (unless the streams just sent them;
  and a HEARTBEAT each wall second of a longer wait), so the companion
  always sees the time it must answer and a fresh observation. A companion stepping every 0.2 s
  of vehicle time thus sees the same flight whatever the load on the machine. Without a stamped
  setpoint for `lockstep_grace_s` (3 s) of wall time the sim runs free (and the 3 s failsafe fires in
  vehicle time); unstamped setpoints (time_boot_ms = 0) never hold the sim back, and a client
  that never stamps costs one grace period at each entry into GUIDED.
- Anything received that is malformed, hostile, not for us or not understood is dropped and
  counted (SYS_STATUS errors_*), never raised; the controller only ever gets finite setpoints.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from controllers.measurements import AttitudeSample, BaroReading, DepthReading, ImuSample, PositionFix, UsblFix
from controllers.rotation import yaw_of_quat
from controllers.types import VelocitySetpoint
from firmware_bridge import frames, modes, telemetry
from firmware_bridge.clock import Clock, SystemClock
from firmware_bridge.link import Link
from firmware_bridge.params import HASH_CHECK, ParamStore
from firmware_bridge.setpoints import GuidedTarget, Limits, decode_local_ned
from sim.fast import ControllerHook

# MAVLink enums used here (common.xml)
MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_STABILIZE_ENABLED = 16
MAV_MODE_FLAG_GUIDED_ENABLED = 8
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_RESULT_FAILED = 4
MAV_PARAM_TYPE_REAL32 = 9
MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_NOTICE = 5
MAV_SEVERITY_INFO = 6
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_GET_MESSAGE_INTERVAL = 510
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520
FORCE_DISARM_MAGIC = 21196
UINT16_MAX = 65535
MAV_FRAME_LOCAL_NED = 1
# capabilities: PARAM_FLOAT | COMMAND_INT | SET_POSITION_TARGET_LOCAL_NED | MAVLINK2
CAPABILITIES = 2 | 8 | 128 | 8192
# SYS_STATUS sensor bits: gyro, accel, absolute pressure, GPS, laser position
_SENSORS = 1 | 2 | 8 | 32 | 256

# message id -> default rate (Hz, vehicle time); 0 = off until requested
DEFAULT_RATES_HZ: dict[int, float] = {
    0: 1.0,  # HEARTBEAT
    1: 1.0,  # SYS_STATUS
    30: 50.0,  # ATTITUDE
    31: 0.0,  # ATTITUDE_QUATERNION
    32: 50.0,  # LOCAL_POSITION_NED
    105: 50.0,  # HIGHRES_IMU (the mean of the IMU samples since the last one)
    24: 10.0,  # GPS_RAW_INT (air positioning; sent as fixes arrive, NO_FIX at 1 Hz without)
    124: 2.0,  # GPS2_RAW (USBL, as above)
    29: 50.0,  # SCALED_PRESSURE (barometer, in air)
    137: 50.0,  # SCALED_PRESSURE2 (depth sensor, in water)
    330: 5.0,  # OBSTACLE_DISTANCE (the 20 ranges)
    132: 5.0,  # DISTANCE_SENSOR (the closest of them)
    85: 10.0,  # POSITION_TARGET_LOCAL_NED (and once at the tick a new setpoint is actuated)
    49: 0.2,  # GPS_GLOBAL_ORIGIN
    242: 0.2,  # HOME_POSITION
}
STREAM_NAMES = {0: "HEARTBEAT", 1: "SYS_STATUS", 30: "ATTITUDE", 31: "ATTITUDE_QUATERNION",
                32: "LOCAL_POSITION_NED", 105: "HIGHRES_IMU", 24: "GPS_RAW_INT", 124: "GPS2_RAW",
                29: "SCALED_PRESSURE", 137: "SCALED_PRESSURE2", 330: "OBSTACLE_DISTANCE",
                132: "DISTANCE_SENSOR", 85: "POSITION_TARGET_LOCAL_NED", 49: "GPS_GLOBAL_ORIGIN",
                242: "HOME_POSITION"}
# the order messages go out within a tick: LOCAL_POSITION_NED last, so a companion that steps
# on it has everything of that tick already
SEND_ORDER = (0, 1, 105, 30, 31, 24, 124, 29, 137, 330, 132, 85, 49, 242, 32)
# one-shot replies to MAV_CMD_REQUEST_MESSAGE beyond the streams
AUTOPILOT_VERSION_ID = 148


@dataclass(frozen=True)
class SitlConfig:
    sysid: int = 1
    compid: int = 1  # MAV_COMP_ID_AUTOPILOT1
    speedup: float = 1.0  # vehicle seconds per wall second; math.inf: as fast as possible
    lockstep: bool | None = None  # None: on when speedup != 1
    lockstep_period_s: float = 0.2  # how far past a stamped setpoint the sim may run
    lockstep_grace_s: float = 3.0  # wall seconds to wait for a stamped setpoint, then run free
    max_lag_s: float = 0.25  # wall seconds behind schedule before the schedule is rebased
    max_chunk_ticks: int = 2  # faster than real time: ticks per sim call (the 50 Hz telemetry period)
    params_per_tick: int = 10  # PARAM_VALUE messages per tick while a list is being sent
    max_reads_per_tick: int = 512  # datagrams read per service call (flood bound)
    statustext_per_s: float = 20.0  # wall rate limit of STATUSTEXT
    origin: frames.GeoOrigin = field(default_factory=frames.GeoOrigin)

    @property
    def lockstep_on(self) -> bool:
        return self.speedup != 1.0 if self.lockstep is None else bool(self.lockstep)


@dataclass
class SitlStats:
    ticks: int = 0
    rejected: int = 0  # valid frames refused (bad values, wrong state)
    foreign: int = 0  # addressed to another system or component
    ignored: int = 0  # message types we do not act on
    handler_errors: int = 0  # exceptions in our handlers (bugs; must stay 0)
    setpoints: int = 0  # accepted SET_POSITION_TARGET_LOCAL_NED
    clamped: int = 0
    failsafes: int = 0
    commands: int = 0
    controller_invalid: int = 0
    lockstep_waits: int = 0
    lockstep_wait_wall_s: float = 0.0
    lockstep_timeouts: int = 0  # waits that ended because no stamped setpoint came in the grace time
    statustext_dropped: int = 0


def _sat16(n: int) -> int:
    return int(min(max(n, 0), 65535))


class SitlAutopilot:
    """The autopilot. `run()` loops until `stop()`; `step_once()` runs one control tick."""

    def __init__(
        self,
        sim,
        link: Link,
        start_position_m,
        start_yaw_rad: float = 0.0,
        config: SitlConfig | None = None,
        clock: Clock | None = None,
        controller_factory: Callable | None = None,
        params: ParamStore | None = None,
        range_layouts: dict[str, telemetry.RangeLayout] | None = None,
        beam_azimuths: dict[str, np.ndarray] | None = None,
        log: Callable[[str], None] | None = None,
    ):
        self.sim = sim
        self.link = link
        self.mav = link.mav
        self.cfg = config if config is not None else SitlConfig()
        self.clock = clock if clock is not None else SystemClock()
        self.params = params if params is not None else ParamStore()
        if controller_factory is None:
            from controllers.geometric import GeometricController

            controller_factory = GeometricController
        self.controller = controller_factory(sim.p, gains=self.params.gains)
        self.range_layouts = range_layouts or {}
        self.beam_az = beam_azimuths or {}
        self.log = log or (lambda s: None)
        self.stats = SitlStats()
        self.dt = float(sim.dt_ctrl_s)
        # vehicle state
        self.armed = False
        self.ever_armed = False
        self.behaviour = modes.HOLD
        self.custom_mode = modes.COPTER_LOITER
        self.target: GuidedTarget | None = None
        self.target_t_s = -math.inf  # vehicle time the target arrived
        self.target_new = False
        self.failsafe = False
        self.setpoint = VelocitySetpoint(np.zeros(3))
        self.home = np.asarray(start_position_m, dtype=float)
        sim.reset(tuple(float(x) for x in start_position_m), yaw_rad=float(start_yaw_rad))
        sim.freeze(True)
        sim.set_controller(None)
        sim.set_rotor_command(np.zeros(4) if self._in_water() else sim.rotor_speed_radps.copy())
        # lockstep
        self.stamp_s = -math.inf
        self.stamp_wall = -math.inf
        # streams (interval in ticks, 0 = off) and sensor buffers
        self.intervals: dict[int, int] = {mid: self._ticks_of_hz(hz) for mid, hz in DEFAULT_RATES_HZ.items()}
        self._imu: list[ImuSample] = []
        self._att: AttitudeSample | None = None
        self._pos_fix: PositionFix | None = None
        self._usbl_fix: UsblFix | None = None
        self._baro: BaroReading | None = None
        self._depth: DepthReading | None = None
        self._last_pos_fix_t = -math.inf
        self._last_usbl_fix_t = -math.inf
        self._last_nofix_sent = {24: -math.inf, 124: -math.inf}
        self._ranges: tuple[np.ndarray, str] | None = None
        self._ranges_t = -math.inf
        self._sent_at: dict[int, int] = {}  # stream id -> tick it was last sent at
        self._param_queue: deque[int] = deque()
        self._status_tokens = self.cfg.statustext_per_s
        self._status_wall = self.clock.monotonic()
        self._running = False
        self._deadline: float | None = None
        self.wall_start = self.clock.monotonic()
        self.sim_start = sim.time_s
        self._controller_warned = False

    # -- helpers ---------------------------------------------------------------------------
    def _ticks_of_hz(self, hz: float) -> int:
        if hz <= 0:
            return 0
        return max(1, int(round(1.0 / (hz * self.dt))))

    def _ticks_of_us(self, interval_us: float) -> int:
        return max(1, int(round(interval_us * 1e-6 / self.dt)))

    @property
    def t(self) -> float:
        return self.sim.time_s

    def _in_water(self) -> bool:
        return self.sim.submerged_fraction >= 0.5

    def _airborne(self) -> bool:
        return not self._in_water() and not self.sim.in_contact()

    def _yaw(self) -> float:
        return yaw_of_quat(self.sim.d.qpos[3:7])

    def statustext(self, severity: int, text: str) -> None:
        now = self.clock.monotonic()
        rate = self.cfg.statustext_per_s
        self._status_tokens = min(rate, self._status_tokens + (now - self._status_wall) * rate)
        self._status_wall = now
        self.log(text)
        if self._status_tokens < 1.0:
            self.stats.statustext_dropped += 1
            return
        self._status_tokens -= 1.0
        self.mav.statustext_send(severity, text.encode("ascii", "replace")[:50])

    # -- the loop --------------------------------------------------------------------------
    def stop(self) -> None:
        self._running = False

    def run(self, until_sim_s: float | None = None) -> None:
        self._running = True
        self.wall_start = self.clock.monotonic()
        self.sim_start = self.t
        self._deadline = self.wall_start
        while self._running and (until_sim_s is None or self.t < until_sim_s - 1e-9):
            self._service_until_due(self._chunk_ticks())
            if not self._running:
                break
            self.step_once(self._chunk_ticks())  # again: what arrived may have changed it

    def _lockstep_active(self, now: float) -> bool:
        return (self.cfg.lockstep_on and self.armed and self.behaviour == modes.GUIDED
                and now - self.stamp_wall <= self.cfg.lockstep_grace_s)

    def _lockstep_blocked(self, now: float) -> bool:
        if not self._lockstep_active(now):
            return False
        return self.t + self.dt > self.stamp_s + self.cfg.lockstep_period_s + 1e-6

    def _chunk_ticks(self) -> int:
        """Ticks to step in one sim call. Real time: 1 (a setpoint acts at the next tick).
        Faster than real time: up to max_chunk_ticks, never past a stream's due tick or the
        lockstep boundary, so every message still goes out at its own instant."""
        if self.cfg.speedup == 1.0 or self.cfg.max_chunk_ticks <= 1:
            return 1
        g = self.cfg.max_chunk_ticks
        for k in self.intervals.values():
            if k:
                g = math.gcd(g, k)
        n = self.stats.ticks
        c = g - n % g  # back onto the streams' grid
        if self._lockstep_active(self.clock.monotonic()):
            left = int(round((self.stamp_s + self.cfg.lockstep_period_s - self.t) / self.dt))
            c = min(c, max(1, left))
        return max(1, c)

    def _service_until_due(self, n_ticks: int = 1) -> None:
        k = self.cfg.speedup
        step_wall = 0.0 if math.isinf(k) else n_ticks * self.dt / k
        self._deadline = (self._deadline if self._deadline is not None else self.clock.monotonic()) + step_wall
        waited = False
        t_wait0 = None
        hb_wall = -math.inf
        while True:
            self._service(0.0)
            now = self.clock.monotonic()
            blocked = self._lockstep_blocked(now)
            if not blocked and now >= self._deadline:
                break
            if blocked:
                if t_wait0 is None:
                    t_wait0 = now
                    self.stats.lockstep_waits += 1
                    # what the companion needs to answer this instant (LOCAL_POSITION_NED last)
                    for mid in (0, 330, 132, 32):
                        if self._sent_at.get(mid) != self.stats.ticks:
                            self._send_stream(mid)
                    hb_wall = now
                elif now - hb_wall >= 1.0:  # a long wait: keep the link alive for ground stations
                    self._send_stream(0)
                    hb_wall = now
                waited = True
                timeout = min(0.05, self.stamp_wall + self.cfg.lockstep_grace_s - now)
            else:
                timeout = self._deadline - now
            self.link.wait(max(0.0, timeout))
        now = self.clock.monotonic()
        if t_wait0 is not None:
            self.stats.lockstep_wait_wall_s += now - t_wait0
            if self.armed and self.behaviour == modes.GUIDED and not self._lockstep_active(now):
                self.stats.lockstep_timeouts += 1
                self.statustext(MAV_SEVERITY_WARNING,
                                f"lockstep: no setpoint for {self.cfg.lockstep_grace_s:g} s, running free")
        if waited or now - self._deadline > self.cfg.max_lag_s:
            self._deadline = now  # rebase: no sprint to catch up after a wait or a stall

    def _service(self, timeout_s: float) -> None:
        if timeout_s > 0:
            self.link.wait(timeout_s)
        for msg in self.link.poll(self.cfg.max_reads_per_tick):
            try:
                self.handle(msg)
            except Exception as err:  # never crash on what a peer sends
                self.stats.handler_errors += 1
                self.log(f"handler error on {msg.get_type()}: {type(err).__name__}: {err}")

    def step_once(self, n_ticks: int = 1) -> None:
        """n control ticks (1 in real time): setpoint -> sim ticks -> sensors -> telemetry."""
        self._update_setpoint()
        if self.target_new:
            self.target_new = False
            self._send_position_target()  # the new setpoint is actuated from this tick
        hook = None
        if self.armed:
            hook = ControllerHook(self.controller, self.setpoint, self.dt)
            self.sim.set_controller(hook)
        self.sim.step(n_ticks * self.dt)
        if hook is not None and hook.refused_ticks:
            self.stats.controller_invalid += hook.refused_ticks
            if not self._controller_warned:
                self._controller_warned = True
                self.statustext(MAV_SEVERITY_WARNING, "controller refused its inputs; last command held")
        self.stats.ticks += n_ticks
        self._collect()
        self._send_params()
        self._send_streams()

    # -- control ---------------------------------------------------------------------------
    def _limits(self) -> Limits:
        b = self.params.bridge
        return Limits(b.max_speed_xy_mps, b.max_speed_z_mps, b.max_yaw_rate_radps)

    def _update_setpoint(self) -> None:
        if not self.armed:
            return
        tgt = self.target if self.behaviour == modes.GUIDED else None
        if tgt is not None and tgt.is_velocity:
            age = self.t - self.target_t_s
            if age > self.params.bridge.setpoint_timeout_s + 1e-9:
                if not self.failsafe:
                    self.failsafe = True
                    self.stats.failsafes += 1
                    self.statustext(MAV_SEVERITY_WARNING,
                                    f"GUIDED: no setpoint for {self.params.bridge.setpoint_timeout_s:g} s, hold")
                tgt = None
        if tgt is None:
            sp = VelocitySetpoint(np.zeros(3))
        else:
            if tgt.position_m is not None:
                b = self.params.bridge
                err = tgt.position_m - self.sim.d.qpos[0:3]
                v = b.position_p_gain_ps * err
                if tgt.velocity_mps is not None:
                    v = v + tgt.velocity_mps
                h = math.hypot(v[0], v[1])
                if h > b.max_speed_xy_mps:
                    v[:2] *= b.max_speed_xy_mps / h
                v[2] = min(max(v[2], -b.max_speed_z_mps), b.max_speed_z_mps)
            else:
                v = tgt.velocity_mps.copy()
            if tgt.yaw_rad is not None:
                sp = VelocitySetpoint(v, yaw_rad=float(tgt.yaw_rad))
            elif tgt.yaw_rate_radps is not None:
                sp = VelocitySetpoint(v, yaw_rate_radps=float(tgt.yaw_rate_radps))
            else:
                sp = VelocitySetpoint(v)
        if not np.isfinite(sp.velocity_mps).all():  # cannot happen; the last line of defence
            sp = VelocitySetpoint(np.zeros(3))
        self.setpoint = sp

    def arm(self) -> None:
        if self.armed:
            return
        self.armed = True
        if not self.ever_armed:
            self.ever_armed = True
            self.sim.freeze(False)
        self.controller.reset()
        self.target = None
        self.failsafe = False
        self.setpoint = VelocitySetpoint(np.zeros(3))
        if self.behaviour == modes.GUIDED:
            self._engage_lockstep()
        self.statustext(MAV_SEVERITY_INFO, "Arming motors")

    def _engage_lockstep(self) -> None:
        """Armed in GUIDED: wait here (up to the grace period) for the first stamped setpoint."""
        self.stamp_s = self.t - self.cfg.lockstep_period_s
        self.stamp_wall = self.clock.monotonic()

    def disarm(self) -> None:
        if not self.armed:
            return
        self.armed = False
        self.sim.set_controller(None)
        self.sim.set_rotor_command(np.zeros(4))
        self.target = None
        self.statustext(MAV_SEVERITY_INFO, "Disarming motors")

    def set_behaviour(self, req: modes.ModeRequest) -> None:
        changed = req.custom_mode != self.custom_mode
        self.behaviour, self.custom_mode = req.behaviour, req.custom_mode
        if changed:
            self.target = None
            self.failsafe = False
            self.stamp_s, self.stamp_wall = -math.inf, -math.inf
            if self.armed and self.behaviour == modes.GUIDED:
                self._engage_lockstep()
            name = modes.COPTER_NAMES.get(req.custom_mode, str(req.custom_mode))
            self.statustext(MAV_SEVERITY_INFO, f"Mode {name}")

    # -- receiving -------------------------------------------------------------------------
    def _for_us(self, target_system, target_component=None) -> bool:
        if int(target_system) not in (0, self.cfg.sysid):
            return False
        return target_component is None or int(target_component) in (0, self.cfg.compid)

    def handle(self, msg) -> None:
        t = msg.get_type()
        h = self._HANDLERS.get(t)
        if h is None:
            self.stats.ignored += 1
            return
        h(self, msg)

    def _h_command(self, msg) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            self.stats.foreign += 1
            return
        self.stats.commands += 1
        cmd = int(msg.command)
        if msg.get_type() == "COMMAND_INT":
            p = [msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z]
        else:
            p = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
        p = [float(v) for v in p]
        result = self._command(cmd, p)
        if result not in (MAV_RESULT_ACCEPTED,):
            self.stats.rejected += 1
        src = msg.get_srcSystem(), msg.get_srcComponent()
        self.mav.command_ack_send(cmd & 0xFFFF, result, 0, 0, src[0], src[1])
        if result == MAV_RESULT_ACCEPTED:
            self._after_command(cmd, p)

    def _command(self, cmd: int, p: list[float]) -> int:
        if cmd == MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] == 1.0:
                self.arm()
                return MAV_RESULT_ACCEPTED
            if p[0] == 0.0:
                if self.armed and self._airborne() and p[1] != FORCE_DISARM_MAGIC:
                    self.statustext(MAV_SEVERITY_WARNING, "Disarm refused: airborne (force: 21196)")
                    return MAV_RESULT_DENIED
                self.disarm()
                return MAV_RESULT_ACCEPTED
            return MAV_RESULT_DENIED
        if cmd == MAV_CMD_DO_SET_MODE:
            if not all(math.isfinite(v) for v in p[:3]):
                return MAV_RESULT_DENIED
            req = modes.decode_set_mode(p[0], p[1], p[2]) if max(abs(v) for v in p[:3]) < 2**32 else None
            if req is None:
                return MAV_RESULT_DENIED
            self.set_behaviour(req)
            return MAV_RESULT_ACCEPTED
        if cmd == MAV_CMD_SET_MESSAGE_INTERVAL:
            mid, interval = p[0], p[1]
            if not (math.isfinite(mid) and math.isfinite(interval)) or int(mid) != mid:
                return MAV_RESULT_DENIED
            mid = int(mid)
            if mid not in DEFAULT_RATES_HZ:
                return MAV_RESULT_UNSUPPORTED
            if interval == -1:
                self.intervals[mid] = 0
            elif interval == 0:
                self.intervals[mid] = self._ticks_of_hz(DEFAULT_RATES_HZ[mid])
            elif 0 < interval <= 1e9:
                self.intervals[mid] = self._ticks_of_us(interval)
            else:
                return MAV_RESULT_DENIED
            return MAV_RESULT_ACCEPTED
        if cmd == MAV_CMD_GET_MESSAGE_INTERVAL:
            if not math.isfinite(p[0]) or int(p[0]) not in DEFAULT_RATES_HZ:
                return MAV_RESULT_UNSUPPORTED if math.isfinite(p[0]) else MAV_RESULT_DENIED
            return MAV_RESULT_ACCEPTED
        if cmd == MAV_CMD_REQUEST_MESSAGE:
            if not math.isfinite(p[0]) or p[0] != int(p[0]):
                return MAV_RESULT_DENIED
            mid = int(p[0])
            return MAV_RESULT_ACCEPTED if mid in DEFAULT_RATES_HZ or mid == AUTOPILOT_VERSION_ID \
                else MAV_RESULT_UNSUPPORTED
        if cmd == MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return MAV_RESULT_ACCEPTED
        return MAV_RESULT_UNSUPPORTED

    def _after_command(self, cmd: int, p: list[float]) -> None:
        """Replies that follow the ACK (the protocol's order)."""
        if cmd == MAV_CMD_GET_MESSAGE_INTERVAL:
            mid = int(p[0])
            n = self.intervals[mid]
            self.mav.message_interval_send(mid, int(round(n * self.dt * 1e6)) if n else -1)
        elif cmd == MAV_CMD_REQUEST_MESSAGE:
            mid = int(p[0])
            if mid == AUTOPILOT_VERSION_ID:
                self._send_autopilot_version()
            else:
                self._send_stream(mid, forced=True)
        elif cmd == MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._send_autopilot_version()

    def _h_set_mode(self, msg) -> None:
        if not self._for_us(msg.target_system):
            self.stats.foreign += 1
            return
        req = modes.decode_set_mode(msg.base_mode, msg.custom_mode, 0)
        src = msg.get_srcSystem(), msg.get_srcComponent()
        if req is None:
            self.stats.rejected += 1
            self.mav.command_ack_send(MAV_CMD_DO_SET_MODE, MAV_RESULT_DENIED, 0, 0, src[0], src[1])
            return
        self.set_behaviour(req)
        self.mav.command_ack_send(MAV_CMD_DO_SET_MODE, MAV_RESULT_ACCEPTED, 0, 0, src[0], src[1])

    def _h_set_position_target(self, msg) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            self.stats.foreign += 1
            return
        if not (self.armed and self.behaviour == modes.GUIDED):
            self.stats.rejected += 1
            return
        tgt, reason = decode_local_ned(msg, self.sim.d.qpos[0:3].copy(), self._yaw(), self._limits())
        if tgt is None:
            self.stats.rejected += 1
            return
        self.stats.setpoints += 1
        self.stats.clamped += int(tgt.clamped)
        self.target = tgt
        self.target_t_s = self.t
        self.target_new = True
        if self.failsafe:
            self.failsafe = False
            self.statustext(MAV_SEVERITY_INFO, "GUIDED: setpoints resumed")
        if tgt.stamp_ms > 0:
            stamp = min(tgt.stamp_ms * 1e-3, self.t)
            if stamp >= self.stamp_s or self.clock.monotonic() - self.stamp_wall > self.cfg.lockstep_grace_s:
                self.stamp_s = stamp
            self.stamp_wall = self.clock.monotonic()

    def _h_param_request_list(self, msg) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            self.stats.foreign += 1
            return
        self._param_queue = deque(range(len(self.params)))  # a repeated request restarts the list

    def _param_id(self, raw) -> str:
        if isinstance(raw, bytes):
            raw = raw.decode("ascii", "replace")
        return str(raw).split("\x00", 1)[0][:16]

    def _h_param_request_read(self, msg) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            self.stats.foreign += 1
            return
        idx = int(msg.param_index)
        if idx < 0:
            name = self._param_id(msg.param_id)
            if name == HASH_CHECK:
                self.mav.param_value_send(HASH_CHECK.encode(), self.params.hash_value(), MAV_PARAM_TYPE_REAL32,
                                          len(self.params), UINT16_MAX)  # index -1 as uint16
                return
            idx = self.params.index_of(name)
        if not 0 <= idx < len(self.params):
            self.stats.rejected += 1
            return
        self._send_param(idx)

    def _h_param_set(self, msg) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            self.stats.foreign += 1
            return
        name = self._param_id(msg.param_id)
        idx = self.params.index_of(name)
        if idx < 0:
            self.stats.rejected += 1
            return
        ok, reason = self.params.set(name, msg.param_value)
        if ok:
            self.controller.set_gains(self.params.gains)
        else:
            self.stats.rejected += 1
            self.statustext(MAV_SEVERITY_WARNING, reason[:50])
        self._send_param(idx)

    def _h_mission_request_list(self, msg) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            self.stats.foreign += 1
            return
        mtype = int(getattr(msg, "mission_type", 0))
        if mtype not in (0, 1, 2):
            self.stats.rejected += 1
            return
        src = msg.get_srcSystem(), msg.get_srcComponent()
        self.mav.mission_count_send(src[0], src[1], 0, mtype)

    def _h_timesync(self, msg) -> None:
        if int(msg.tc1) == 0:
            self.mav.timesync_send(int(self.t * 1e9), int(msg.ts1))

    _HANDLERS: dict = {}

    # -- sensors ---------------------------------------------------------------------------
    def _collect(self) -> None:
        for m in self.sim.drain_measurements():
            if isinstance(m, ImuSample):
                self._imu.append(m)
            elif isinstance(m, AttitudeSample):
                self._att = m
            elif isinstance(m, PositionFix):
                self._pos_fix = m
                self._last_pos_fix_t = m.t_s
            elif isinstance(m, UsblFix):
                self._usbl_fix = m
                self._last_usbl_fix_t = m.t_s
            elif isinstance(m, BaroReading):
                self._baro = m
            elif isinstance(m, DepthReading):
                self._depth = m

    # -- sending ---------------------------------------------------------------------------
    def _send_param(self, idx: int) -> None:
        s = self.params.specs[idx]
        self.mav.param_value_send(s.name.encode(), self.params.value(idx), MAV_PARAM_TYPE_REAL32,
                                  len(self.params), idx)

    def _send_params(self) -> None:
        for _ in range(min(self.cfg.params_per_tick, len(self._param_queue))):
            self._send_param(self._param_queue.popleft())

    def _send_streams(self) -> None:
        n = self.stats.ticks
        for mid in SEND_ORDER:
            k = self.intervals.get(mid, 0)
            if k and n % k == 0:  # the chunking lands on every due tick
                self._send_stream(mid)
                self._sent_at[mid] = n

    def _send_autopilot_version(self) -> None:
        uid2 = [0] * 18
        self.mav.autopilot_version_send(CAPABILITIES, (0 << 24) | (1 << 16), 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                        0, 0, self.cfg.sysid, uid2)

    def _heartbeat(self):
        base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV_MODE_FLAG_STABILIZE_ENABLED | MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            base |= MAV_MODE_FLAG_SAFETY_ARMED
        status = MAV_STATE_CRITICAL if self.failsafe else MAV_STATE_ACTIVE if self.armed else MAV_STATE_STANDBY
        return self.mav.heartbeat_encode(MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_ARDUPILOTMEGA, base, self.custom_mode,
                                         status, 3)

    def _sys_status(self):
        ls = self.link.stats
        s = self.stats
        drop = int(10000 * ls.bad_datagrams / ls.datagrams) if ls.datagrams else 0
        return self.mav.sys_status_encode(_SENSORS, _SENSORS, _SENSORS, 0, UINT16_MAX, -1, -1, _sat16(drop),
                                          _sat16(ls.bad_datagrams), _sat16(ls.bad_frames), _sat16(s.rejected),
                                          _sat16(s.handler_errors), _sat16(s.failsafes), 0, 0, 0)

    def _send_position_target(self) -> None:
        sp = self.setpoint
        v = frames.enu_to_ned(sp.velocity_mps)
        mask = 0x0DC7
        yaw = yaw_rate = 0.0
        if not math.isnan(sp.yaw_rad):
            mask, yaw = 0x09C7, frames.yaw_enu_to_ned(sp.yaw_rad)
        elif not math.isnan(sp.yaw_rate_radps):
            mask, yaw_rate = 0x05C7, -sp.yaw_rate_radps
        self.mav.position_target_local_ned_send(telemetry.msec(self.t), MAV_FRAME_LOCAL_NED, mask, 0.0, 0.0, 0.0,
                                                float(v[0]), float(v[1]), float(v[2]), 0.0, 0.0, 0.0, yaw, yaw_rate)

    def _send_stream(self, mid: int, forced: bool = False) -> None:
        mav, t, sim = self.mav, self.t, self.sim
        if mid == 0:
            mav.send(self._heartbeat())
        elif mid == 1:
            mav.send(self._sys_status())
        elif mid == 30:
            q = self._att.quat_wxyz if self._att is not None else sim.d.qpos[3:7]
            ta = self._att.t_s if self._att is not None else t
            mav.send(telemetry.attitude(mav, ta, q, sim.d.qvel[3:6]))
        elif mid == 31:
            q = sim.d.qpos[3:7]
            qn = frames.rot_to_quat(frames.rot_enu_flu_to_ned_frd(frames.quat_to_rot(q)))
            w = frames.flu_to_frd(sim.d.qvel[3:6])
            mav.attitude_quaternion_send(telemetry.msec(t), *(float(c) for c in qn), float(w[0]), float(w[1]),
                                         float(w[2]), [0.0, 0.0, 0.0, 0.0])
        elif mid == 32:
            mav.send(telemetry.local_position_ned(mav, t, sim.d.qpos[0:3], sim.d.qvel[0:3]))
        elif mid == 105:
            if self._imu:
                g = np.mean([s.gyro_radps for s in self._imu], axis=0)
                a = np.mean([s.accel_mps2 for s in self._imu], axis=0)
                mav.send(telemetry.highres_imu(mav, self._imu[-1].t_s, g, a))
                self._imu = []
        elif mid == 24:
            self._send_fix(24, self._pos_fix, self._last_pos_fix_t, forced)
            self._pos_fix = None
        elif mid == 124:
            self._send_fix(124, self._usbl_fix, self._last_usbl_fix_t, forced)
            self._usbl_fix = None
        elif mid == 29:
            if self._baro is not None:
                mav.send(telemetry.scaled_pressure_baro(mav, self._baro))
                self._baro = None
        elif mid == 137:
            if self._depth is not None:
                mav.send(telemetry.scaled_pressure_depth(mav, self._depth))
                self._depth = None
        elif mid in (330, 132):
            if self._ranges is None or self._ranges_t != t:
                self._ranges = sim.obs_ranges()
                self._ranges_t = t
            r, kind = self._ranges
            if mid == 330:
                layout = self.range_layouts.get(kind, telemetry.RangeLayout(0.0, 0.0))
                mav.send(telemetry.obstacle_distance(mav, t, r, kind, layout))
            else:
                az = self.beam_az.get(kind, np.zeros(telemetry.N_RANGES))
                mav.send(telemetry.distance_sensor(mav, t, r, kind, az))
        elif mid == 85:
            if self.armed:
                self._send_position_target()
        elif mid == 49:
            o = self.cfg.origin
            lat, lon, alt = o.to_geodetic((0.0, 0.0, 0.0))
            mav.gps_global_origin_send(lat, lon, alt, telemetry.usec(t))
        elif mid == 242:
            o = self.cfg.origin
            lat, lon, alt = o.to_geodetic(self.home)
            hn = frames.enu_to_ned(self.home)
            mav.home_position_send(lat, lon, alt, float(hn[0]), float(hn[1]), float(hn[2]), [1.0, 0.0, 0.0, 0.0],
                                   0.0, 0.0, 0.0, telemetry.usec(t))

    def _send_fix(self, mid: int, fix, last_t: float, forced: bool) -> None:
        mav, t = self.mav, self.t
        enc = telemetry.gps_raw_int if mid == 24 else telemetry.gps2_raw
        if fix is not None:
            mav.send(enc(mav, self.cfg.origin, fix, t))
        elif forced or (t - last_t > 1.0 and t - self._last_nofix_sent[mid] >= 1.0):
            self._last_nofix_sent[mid] = t
            mav.send(enc(mav, self.cfg.origin, None, t))

    # -- reporting -------------------------------------------------------------------------
    def summary(self) -> dict:
        wall = self.clock.monotonic() - self.wall_start
        sim_s = self.t - self.sim_start
        ls = self.link.stats
        return {
            "sim_s": round(sim_s, 3),
            "wall_s": round(wall, 3),
            "speedup": round(sim_s / wall, 2) if wall > 0 else None,
            "armed": self.armed,
            "mode": modes.COPTER_NAMES.get(self.custom_mode, str(self.custom_mode)),
            "datagrams": ls.datagrams,
            "bad_datagrams": ls.bad_datagrams,
            "bad_frames": ls.bad_frames,
            "sent": ls.sent,
            **{k: v for k, v in self.stats.__dict__.items()},
        }


SitlAutopilot._HANDLERS = {
    "COMMAND_LONG": SitlAutopilot._h_command,
    "COMMAND_INT": SitlAutopilot._h_command,
    "SET_MODE": SitlAutopilot._h_set_mode,
    "SET_POSITION_TARGET_LOCAL_NED": SitlAutopilot._h_set_position_target,
    "PARAM_REQUEST_LIST": SitlAutopilot._h_param_request_list,
    "PARAM_REQUEST_READ": SitlAutopilot._h_param_request_read,
    "PARAM_SET": SitlAutopilot._h_param_set,
    "MISSION_REQUEST_LIST": SitlAutopilot._h_mission_request_list,
    "TIMESYNC": SitlAutopilot._h_timesync,
}

__all__ = ["SitlAutopilot", "SitlConfig", "DEFAULT_RATES_HZ", "STREAM_NAMES"]
