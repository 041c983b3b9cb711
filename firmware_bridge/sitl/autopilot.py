"""The simulated HUAUV as a MAVLink autopilot: the MuJoCo sim and the geometric controller behind
a MAVLink 2 endpoint that speaks like ArduCopter (and accepts PX4's OFFBOARD where unambiguous).
docs/mavlink.md has the protocol; docs/design.md places this in firmware_bridge (the MAVLink edge).

This module is the scheduler: one loop, one thread, one control tick per iteration (100 Hz
vehicle time; two ticks per call faster than real time):

    service the link until the tick's wall deadline (K x real time; lockstep may hold it) ->
    the setpoint (guided.py) -> sim.step with the controller as the inner-loop hook -> collect
    sensor messages (sensors.py) -> battery (battery.py) -> the parameters and telemetry due

The parts, one job each:
- commands.py: COMMAND_LONG / COMMAND_INT dispatch, arming, modes (SET_MODE, DO_SET_MODE),
  NAV_TAKEOFF / NAV_LAND / NAV_RETURN_TO_LAUNCH, message intervals and requests;
- params.py: the PARAM protocol over firmware_bridge.params.ParamStore;
- guided.py: the GUIDED adapter (SET_POSITION_TARGET_LOCAL_NED targets, the setpoint failsafe,
  takeoff, RTL, LAND) into VelocitySetpoints with controllers/guided.py's laws;
- streams.py: the one STREAMS table (pymavlink's message ids) and the encoders;
- lockstep.py: the opt-in lockstep; health.py: SYS_STATUS health, pre-arm, landed state;
  sensors.py: the sensor buffer; battery.py: the battery model.

The vehicle's state lives here (armed, mode, target, setpoint, home); the parts read and change
it through the autopilot they are given. Anything received that is malformed, hostile, not for
us or not understood is dropped and counted (SYS_STATUS errors_*), never raised.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from controllers import guided as laws
from controllers.rotation import yaw_of_quat
from controllers.types import VelocitySetpoint
from firmware_bridge import frames, modes, telemetry
from firmware_bridge.clock import Clock, SystemClock
from firmware_bridge.link import Link
from firmware_bridge.params import ParamStore
from firmware_bridge.setpoints import GuidedTarget
from firmware_bridge.sitl import commands, guided, health, streams
from firmware_bridge.sitl import params as param_protocol
from firmware_bridge.sitl.battery import Battery, BatteryModel, rotor_shaft_power_w
from firmware_bridge.sitl.lockstep import Lockstep
from firmware_bridge.sitl.sensors import SensorBuffer
from firmware_bridge.sitl.streams import DEFAULT_RATES_HZ, LOCKSTEP_SNAPSHOT
from sim.fast import ControllerHook

M = mavlink


@dataclass(frozen=True)
class SitlConfig:
    sysid: int = 1
    compid: int = M.MAV_COMP_ID_AUTOPILOT1
    speedup: float = 1.0  # vehicle seconds per wall second; math.inf: as fast as possible
    lockstep: bool | None = None  # None: on when speedup != 1
    lockstep_period_s: float = laws.NAV_STEP_S  # how far past a stamped setpoint the sim may run
    lockstep_grace_s: float = 3.0  # wall seconds to wait for a stamped setpoint, then run free
    max_lag_s: float = 0.25  # wall seconds behind schedule before the schedule is rebased
    max_chunk_ticks: int = 2  # faster than real time: ticks per sim call (the 50 Hz telemetry period)
    params_per_tick: int = 10  # PARAM_VALUE messages per tick while a list is being sent
    max_reads_per_tick: int = 512  # datagrams read per service call (flood bound)
    statustext_per_s: float = 20.0  # wall rate limit of STATUSTEXT
    origin: frames.GeoOrigin = field(default_factory=frames.GeoOrigin)  # where world (0, 0, 0) is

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
    lockstep_future_stamps: int = 0  # the lockstep client's stamps ahead of vehicle time (not stamps)
    statustext_dropped: int = 0
    mode_vehicle_s: dict = field(default_factory=dict)  # armed vehicle seconds per mode name
    mode_wall_s: dict = field(default_factory=dict)  # the wall seconds they took
    mode_cpu_s: dict = field(default_factory=dict)  # and this process's CPU seconds (load-independent)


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
        self.water_z = float(getattr(sim, "water_z", 0.0))
        # vehicle state
        self.armed = False
        self.ever_armed = False
        self.behaviour = modes.HOLD
        self.custom_mode = modes.COPTER_LOITER
        self.target: GuidedTarget | None = None
        self.target_t_s = -math.inf  # vehicle time the target arrived
        self.target_new = False
        self.takeoff_z: float | None = None  # world z of a NAV_TAKEOFF in progress
        self.failsafe = False
        self.setpoint = VelocitySetpoint(np.zeros(3))
        start = np.asarray(start_position_m, dtype=float)
        self.home = np.array([start[0], start[1], self.water_z])  # the surface below the spawn point
        self.mode_anchor = start.copy()  # RTL: return altitude in [2]; LAND: the xy it holds
        self.land_from_air = True
        self.on_water = False  # LAND finished on the surface, still armed (a vehicle that would sink)
        sim.reset(tuple(float(x) for x in start_position_m), yaw_rad=float(start_yaw_rad))
        sim.freeze(True)
        sim.set_controller(None)
        sim.set_rotor_command(np.zeros(4) if self.in_water() else sim.rotor_speed_radps.copy())
        self.lockstep = Lockstep(self.cfg.lockstep_on, self.cfg.lockstep_period_s, self.cfg.lockstep_grace_s)
        self.battery = Battery(BatteryModel(capacity_mah=self.params.bridge.battery_capacity_mah))
        # streams (interval in ticks, 0 = off) and sensor buffers
        self.intervals: dict[int, int] = {mid: streams.ticks_of_hz(hz, self.dt) for mid, hz in DEFAULT_RATES_HZ.items()}
        self.sensors = SensorBuffer()
        self.sent_at: dict[int, int] = {}  # stream id -> tick it was last sent at
        self._grid_key: tuple | None = None  # the intervals _grid was computed from
        self._grid = 1
        self.due_plan: tuple = ((), ())  # streams.send_due's (intervals, enabled streams)
        self.param_server = param_protocol.ParamServer(self.params, self.mav, self.cfg.params_per_tick)
        self._status_tokens = self.cfg.statustext_per_s
        self._status_wall = self.clock.monotonic()
        self._running = False
        self._deadline: float | None = None
        self.wall_start = self.clock.monotonic()
        self.sim_start = sim.time_s
        self._acct_wall = self.wall_start
        self._acct_cpu = time.process_time()
        self._controller_warned = False
        self._cpu_start = time.process_time()

    # -- state ---------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.sim.time_s

    @property
    def mode_name(self) -> str:
        return modes.COPTER_NAMES.get(self.custom_mode, str(self.custom_mode))

    def in_water(self) -> bool:
        return self.sim.submerged_fraction >= 0.5

    def airborne(self) -> bool:
        return not self.in_water() and not self.sim.in_contact()

    def yaw(self) -> float:
        return yaw_of_quat(self.sim.d.qpos[3:7])

    def guided_armed(self) -> bool:
        return self.armed and self.behaviour == modes.GUIDED

    def health(self) -> dict[str, bool]:
        """The checks SYS_STATUS reports and arming needs, from what the sensors last said."""
        return health.health(self.t, self.sensors, self.battery.remaining, self.stats.controller_invalid == 0)

    def landed_state(self) -> int:
        return health.landed_state(self.armed, self.behaviour, self.on_water, self.takeoff_z is not None)

    def for_us(self, target_system, target_component=None) -> bool:
        if int(target_system) not in (0, self.cfg.sysid):
            return False
        return target_component is None or int(target_component) in (0, self.cfg.compid)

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

    def handle(self, msg) -> None:
        h = HANDLERS.get(msg.get_type())
        if h is None:
            self.stats.ignored += 1
            return
        h(self, msg)

    # -- the loop --------------------------------------------------------------------------
    def stop(self) -> None:
        self._running = False

    def run(self, until_sim_s: float | None = None) -> None:
        self._running = True
        self.wall_start = self.clock.monotonic()
        self._acct_wall = self.wall_start
        self.sim_start = self.t
        self._deadline = self.wall_start
        self._cpu_start = self._acct_cpu = time.process_time()
        while self._running and (until_sim_s is None or self.t < until_sim_s - 1e-9):
            self._service_until_due(self._chunk_ticks())
            if not self._running:
                break
            self.step_once(self._chunk_ticks())  # again: what arrived may have changed it

    def _chunk_ticks(self) -> int:
        """Ticks to step in one sim call. Real time: 1 (a setpoint acts at the next tick).
        Faster than real time: up to max_chunk_ticks, never past a stream's due tick or the
        lockstep boundary, so every message still goes out at its own instant."""
        if self.cfg.speedup == 1.0 or self.cfg.max_chunk_ticks <= 1:
            return 1
        key = tuple(self.intervals.values())
        if key != self._grid_key:  # the streams' grid, recomputed when an interval changes
            g = self.cfg.max_chunk_ticks
            for k in key:
                if k:
                    g = math.gcd(g, k)
            self._grid_key, self._grid = key, g
        g = self._grid
        n = self.stats.ticks
        c = g - n % g  # back onto the streams' grid
        if self.lockstep.active(self.clock.monotonic(), self.guided_armed()):
            c = min(c, max(1, self.lockstep.ticks_left(self.t, self.dt)))
        return max(1, c)

    def _service_until_due(self, n_ticks: int = 1) -> None:
        k = self.cfg.speedup
        step_wall = 0.0 if math.isinf(k) else n_ticks * self.dt / k
        self._deadline = (self._deadline if self._deadline is not None else self.clock.monotonic()) + step_wall
        ls = self.lockstep
        waited = False
        t_wait0 = None
        hb_wall = -math.inf
        while True:
            self._service(0.0)
            now = self.clock.monotonic()
            blocked = ls.blocked(self.t, self.dt, now, self.guided_armed())
            if not blocked and now >= self._deadline:
                break
            self.link.coalesce(False)  # all that is held goes out before any wait
            if blocked:
                if t_wait0 is None:
                    t_wait0 = now
                    self.stats.lockstep_waits += 1
                    with self.link.batch():  # what the companion needs to answer this instant
                        streams.send_snapshot(self)
                    hb_wall = now
                elif now - hb_wall >= 1.0:  # a long wait: keep the link alive for ground stations
                    streams.send_stream(self, M.MAVLINK_MSG_ID_HEARTBEAT)
                    hb_wall = now
                waited = True
                timeout = min(0.05, ls.stamp_wall + ls.grace_s - now)
            else:
                timeout = self._deadline - now
            self.link.wait(max(0.0, timeout))
        now = self.clock.monotonic()
        if t_wait0 is not None:
            self.stats.lockstep_wait_wall_s += now - t_wait0
            if self.guided_armed() and not ls.active(now, True):
                self.stats.lockstep_timeouts += 1
                self.statustext(M.MAV_SEVERITY_WARNING, f"lockstep: no setpoint for {ls.grace_s:g} s, running free")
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
        guided.update_setpoint(self)
        if self.target_new:
            self.target_new = False
            streams.send_position_target(self)  # the new setpoint is actuated from this tick
        hook = None
        if self.armed:
            hook = ControllerHook(self.controller, self.setpoint, self.dt)
            self.sim.set_controller(hook)
        mode = self.mode_name if self.armed else None
        self.sim.step(n_ticks * self.dt)
        if hook is not None and hook.refused_ticks:
            self.stats.controller_invalid += hook.refused_ticks
            if not self._controller_warned:
                self._controller_warned = True
                self.statustext(M.MAV_SEVERITY_WARNING, "controller refused its inputs; last command held")
        self.stats.ticks += n_ticks
        power = rotor_shaft_power_w(getattr(self.sim, "thrust_n", np.zeros(4)), self.sim.rotor_speed_radps,
                                    self.sim.p.moment_constant_m) if self.armed else 0.0
        self.battery.step(power, n_ticks * self.dt)
        now = self.clock.monotonic()
        cpu = time.process_time()
        if mode is not None:
            st = self.stats
            st.mode_vehicle_s[mode] = st.mode_vehicle_s.get(mode, 0.0) + n_ticks * self.dt
            st.mode_wall_s[mode] = st.mode_wall_s.get(mode, 0.0) + (now - self._acct_wall)
            st.mode_cpu_s[mode] = st.mode_cpu_s.get(mode, 0.0) + (cpu - self._acct_cpu)
        self._acct_wall = now
        self._acct_cpu = cpu
        self.sensors.collect(self.sim.drain_measurements())
        guided.check_landed(self)
        # lockstep holds the sim here: the snapshot goes out with this tick's telemetry
        ls, guided_armed = self.lockstep, self.guided_armed()
        at_boundary = ls.blocked(self.t, self.dt, now, guided_armed)
        # within a lockstep step the companion waits for the boundary anyway: the ticks'
        # telemetry is coalesced into full datagrams, all written at the boundary at the latest
        self.link.coalesce(not at_boundary and ls.active(now, guided_armed))
        with self.link.batch():  # this tick's telemetry: one datagram (or coalesced)
            self.param_server.send_queued()
            streams.send_due(self, LOCKSTEP_SNAPSHOT if at_boundary else ())
        if at_boundary:
            self.link.coalesce(False)

    # -- reporting -------------------------------------------------------------------------
    def summary(self) -> dict:
        wall = self.clock.monotonic() - self.wall_start
        sim_s = self.t - self.sim_start
        ls = self.link.stats
        st = self.stats
        speedups = {k: round(st.mode_vehicle_s[k] / st.mode_wall_s[k], 2) for k in st.mode_vehicle_s
                    if st.mode_wall_s.get(k, 0.0) > 0}
        return {
            "sim_s": round(sim_s, 3),
            "wall_s": round(wall, 3),
            "speedup": round(sim_s / wall, 2) if wall > 0 else None,
            "cpu_s": round(time.process_time() - self._cpu_start, 3),  # this process's CPU time in run()
            "mode_speedup": speedups,
            "armed": self.armed,
            "mode": self.mode_name,
            "battery_consumed_mah": round(self.battery.consumed_mah, 2),
            "battery_energy_j": round(self.battery.energy_j, 1),
            "datagrams": ls.datagrams,
            "bad_datagrams": ls.bad_datagrams,
            "bad_frames": ls.bad_frames,
            "sent": ls.sent,
            **{k: (round(v, 3) if isinstance(v, float) else
                   {m: round(x, 3) for m, x in v.items()} if isinstance(v, dict) else v)
               for k, v in st.__dict__.items()},
        }


HANDLERS: dict[str, Callable] = {  # message type -> handler(ap, msg)
    "COMMAND_LONG": commands.handle_command,
    "COMMAND_INT": commands.handle_command,
    "SET_MODE": commands.handle_set_mode,
    "SET_POSITION_TARGET_LOCAL_NED": guided.handle_set_position_target,
    "PARAM_REQUEST_LIST": param_protocol.handle_request_list,
    "PARAM_REQUEST_READ": param_protocol.handle_request_read,
    "PARAM_SET": param_protocol.handle_set,
    "MISSION_REQUEST_LIST": commands.handle_mission_request_list,
    "TIMESYNC": commands.handle_timesync,
}

__all__ = ["HANDLERS", "SitlAutopilot", "SitlConfig", "SitlStats"]
