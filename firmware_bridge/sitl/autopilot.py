"""The simulated HUAUV as a MAVLink autopilot: the MuJoCo sim and the geometric controller behind
a MAVLink 2 endpoint that speaks like ArduCopter (and accepts PX4's OFFBOARD where unambiguous).

One loop, one thread, one control tick per iteration (100 Hz sim time):

    service the link until the tick's wall deadline (K x real time) -> pick the setpoint (mode,
    guided target, failsafe) -> sim.step(one tick) with the controller as the inner-loop hook ->
    collect sensor messages -> send the telemetry that is due

The parts (docs/mavlink.md has the full protocol): streams.py (the one STREAMS table),
lockstep.py (the opt-in lockstep), sensors.py (sensor buffering and ages), battery.py (the
battery model), controllers.guided (the guidance laws of GUIDED position targets, RTL and LAND),
firmware_bridge.modes (mode numbers), firmware_bridge.params (the PARAM protocol's store).

Behaviour:
- Spawn hold: until first armed the vehicle is held at the task's start pose (sim.freeze), as
  the paper's Gazebo world spawns it; disarmed after that, the rotors stop and physics acts.
- Home is the water surface below the spawn point: where this vehicle lands. HOME_POSITION,
  GLOBAL_POSITION_INT.relative_alt, NAV_TAKEOFF's altitude and RTL_ALT are heights above it.
- Arm/disarm by MAV_CMD_COMPONENT_ARM_DISARM. Arming needs the pre-arm checks (a position fix
  in the last 1.5 s, IMU and attitude in the last 0.1 s; SYS_STATUS reports them) and a mode
  that can arm (not RTL or LAND): MAV_RESULT_FAILED and a "PreArm:" STATUSTEXT otherwise,
  unless forced (param2 21196). Disarming while airborne (not in water, no contact) needs the
  force value too, as ArduPilot and PX4 require.
- Modes (firmware_bridge.modes): LOITER/POSHOLD/BRAKE hold, GUIDED, RTL, LAND.
- GUIDED follows SET_POSITION_TARGET_LOCAL_NED (firmware_bridge.setpoints) and
  MAV_CMD_NAV_TAKEOFF (climb to param7 m above home, hold there). A velocity target older than
  GUID_TIMEOUT (3 s) of vehicle time stops the vehicle and holds, as ArduPilot does; the next
  setpoint resumes. MAV_CMD_NAV_LAND starts LAND, MAV_CMD_NAV_RETURN_TO_LAUNCH RTL.
- Lockstep (lockstep.py): only for a client that opted in; a client's time_boot_ms is never
  trusted otherwise. Where the sim waits it sends HEARTBEAT, OBSTACLE_DISTANCE, DISTANCE_SENSOR
  and LOCAL_POSITION_NED of that instant (unless the streams just sent them; and a HEARTBEAT each
  wall second of a longer wait), so the companion always sees the time it must answer.
- Anything received that is malformed, hostile, not for us or not understood is dropped and
  counted (SYS_STATUS errors_*), never raised; the controller only ever gets finite setpoints.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from controllers import guided
from controllers.rotation import yaw_of_quat
from controllers.types import VelocitySetpoint
from firmware_bridge import frames, modes, telemetry
from firmware_bridge.clock import Clock, SystemClock
from firmware_bridge.link import Link
from firmware_bridge.params import HASH_CHECK, ParamStore
from firmware_bridge.setpoints import GuidedTarget, Limits, decode_local_ned
from firmware_bridge.sitl.battery import Battery, BatteryModel, rotor_shaft_power_w
from firmware_bridge.sitl.lockstep import LOCKSTEP_COMMAND, Lockstep
from firmware_bridge.sitl.sensors import SensorBuffer
from firmware_bridge.sitl.streams import BY_ID, DEFAULT_RATES_HZ, LOCKSTEP_SNAPSHOT, STREAMS
from sim.fast import ControllerHook

M = mavlink
FORCE_DISARM_MAGIC = 21196
UINT16_MAX = 65535
# capabilities: PARAM_FLOAT | COMMAND_INT | SET_POSITION_TARGET_LOCAL_NED | MAVLINK2
CAPABILITIES = (M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2)
_SENSORS = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | M.MAV_SYS_STATUS_SENSOR_GPS
            | M.MAV_SYS_STATUS_SENSOR_LASER_POSITION | M.MAV_SYS_STATUS_AHRS | M.MAV_SYS_STATUS_SENSOR_BATTERY
            | M.MAV_SYS_STATUS_PREARM_CHECK)
PREARM_FIX_AGE_S = 1.5  # a position fix (air positioning or USBL) this recent
PREARM_IMU_AGE_S = 0.1
TAKEOFF_DONE_M = 0.2  # within this of the takeoff altitude: TAKEOFF ends (landed_state IN_AIR)


@dataclass(frozen=True)
class SitlConfig:
    sysid: int = 1
    compid: int = M.MAV_COMP_ID_AUTOPILOT1
    speedup: float = 1.0  # vehicle seconds per wall second; math.inf: as fast as possible
    lockstep: bool | None = None  # None: on when speedup != 1
    lockstep_period_s: float = guided.NAV_STEP_S  # how far past a stamped setpoint the sim may run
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
        self._mode_anchor = start.copy()  # RTL: return altitude in [2]; LAND: the xy it holds
        self._land_from_air = True
        self.on_water = False  # LAND finished on the surface, still armed (a vehicle that would sink)
        sim.reset(tuple(float(x) for x in start_position_m), yaw_rad=float(start_yaw_rad))
        sim.freeze(True)
        sim.set_controller(None)
        sim.set_rotor_command(np.zeros(4) if self._in_water() else sim.rotor_speed_radps.copy())
        self.lockstep = Lockstep(self.cfg.lockstep_on, self.cfg.lockstep_period_s, self.cfg.lockstep_grace_s)
        self.battery = Battery(BatteryModel(capacity_mah=self.params.bridge.battery_capacity_mah))
        # streams (interval in ticks, 0 = off) and sensor buffers
        self.intervals: dict[int, int] = {mid: self._ticks_of_hz(hz) for mid, hz in DEFAULT_RATES_HZ.items()}
        self.sensors = SensorBuffer()
        self._sent_at: dict[int, int] = {}  # stream id -> tick it was last sent at
        self._param_queue: deque[int] = deque()
        self._status_tokens = self.cfg.statustext_per_s
        self._status_wall = self.clock.monotonic()
        self._running = False
        self._deadline: float | None = None
        self.wall_start = self.clock.monotonic()
        self.sim_start = sim.time_s
        self._acct_wall = self.wall_start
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

    @property
    def mode_name(self) -> str:
        return modes.COPTER_NAMES.get(self.custom_mode, str(self.custom_mode))

    def _in_water(self) -> bool:
        return self.sim.submerged_fraction >= 0.5

    def _airborne(self) -> bool:
        return not self._in_water() and not self.sim.in_contact()

    def _yaw(self) -> float:
        return yaw_of_quat(self.sim.d.qpos[3:7])

    def _guided_armed(self) -> bool:
        return self.armed and self.behaviour == modes.GUIDED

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

    # -- health ----------------------------------------------------------------------------
    def health(self) -> dict[str, bool]:
        """The checks SYS_STATUS reports and arming needs, from what the sensors last said."""
        t, s = self.t, self.sensors
        h = {
            "imu": t - s.imu_t <= PREARM_IMU_AGE_S,
            "attitude": t - s.att_t <= PREARM_IMU_AGE_S and self.stats.controller_invalid == 0,
            "pressure": t - s.pressure_t <= 1.0,
            "position_fix": s.fix_age_s(t) <= PREARM_FIX_AGE_S,
            "battery": self.battery.remaining > 0.1,
        }
        h["prearm"] = h["imu"] and h["attitude"] and h["position_fix"] and h["battery"]
        return h

    def _health_bits(self) -> int:
        h = self.health()
        bits = M.MAV_SYS_STATUS_SENSOR_LASER_POSITION
        for name, bit in (("imu", M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL),
                          ("attitude", M.MAV_SYS_STATUS_AHRS), ("pressure", M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE),
                          ("position_fix", M.MAV_SYS_STATUS_SENSOR_GPS), ("battery", M.MAV_SYS_STATUS_SENSOR_BATTERY),
                          ("prearm", M.MAV_SYS_STATUS_PREARM_CHECK)):
            if h[name]:
                bits |= bit
        return bits

    def landed_state(self) -> int:
        if not self.armed:
            return M.MAV_LANDED_STATE_ON_GROUND
        if self.behaviour == modes.LAND:
            return M.MAV_LANDED_STATE_ON_GROUND if self.on_water else M.MAV_LANDED_STATE_LANDING
        if self.takeoff_z is not None and self.behaviour == modes.GUIDED:
            return M.MAV_LANDED_STATE_TAKEOFF
        return M.MAV_LANDED_STATE_IN_AIR

    # -- the loop --------------------------------------------------------------------------
    def stop(self) -> None:
        self._running = False

    def run(self, until_sim_s: float | None = None) -> None:
        self._running = True
        self.wall_start = self.clock.monotonic()
        self._acct_wall = self.wall_start
        self.sim_start = self.t
        self._deadline = self.wall_start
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
        g = self.cfg.max_chunk_ticks
        for k in self.intervals.values():
            if k:
                g = math.gcd(g, k)
        n = self.stats.ticks
        c = g - n % g  # back onto the streams' grid
        if self.lockstep.active(self.clock.monotonic(), self._guided_armed()):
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
            blocked = ls.blocked(self.t, self.dt, now, self._guided_armed())
            if not blocked and now >= self._deadline:
                break
            if blocked:
                if t_wait0 is None:
                    t_wait0 = now
                    self.stats.lockstep_waits += 1
                    for mid in LOCKSTEP_SNAPSHOT:  # what the companion needs to answer this instant
                        if self._sent_at.get(mid) != self.stats.ticks:
                            self._send_stream(mid)
                    hb_wall = now
                elif now - hb_wall >= 1.0:  # a long wait: keep the link alive for ground stations
                    self._send_stream(M.MAVLINK_MSG_ID_HEARTBEAT)
                    hb_wall = now
                waited = True
                timeout = min(0.05, ls.stamp_wall + ls.grace_s - now)
            else:
                timeout = self._deadline - now
            self.link.wait(max(0.0, timeout))
        now = self.clock.monotonic()
        if t_wait0 is not None:
            self.stats.lockstep_wait_wall_s += now - t_wait0
            if self._guided_armed() and not ls.active(now, True):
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
        self._update_setpoint()
        if self.target_new:
            self.target_new = False
            self.send_position_target()  # the new setpoint is actuated from this tick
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
        if mode is not None:
            st = self.stats
            st.mode_vehicle_s[mode] = st.mode_vehicle_s.get(mode, 0.0) + n_ticks * self.dt
            st.mode_wall_s[mode] = st.mode_wall_s.get(mode, 0.0) + (now - self._acct_wall)
        self._acct_wall = now
        self.sensors.collect(self.sim.drain_measurements())
        self._check_landed()
        self._send_params()
        self._send_streams()

    # -- control: the GUIDED adapter and the autonomous modes ------------------------------
    def _limits(self) -> Limits:
        b = self.params.bridge
        return Limits(b.max_speed_xy_mps, b.max_speed_z_mps, b.max_yaw_rate_radps)

    def _guided_setpoint(self) -> VelocitySetpoint:
        tgt = self.target
        if tgt is not None and tgt.is_velocity:
            age = self.t - self.target_t_s
            if age > self.params.bridge.setpoint_timeout_s + 1e-9:
                if not self.failsafe:
                    self.failsafe = True
                    self.stats.failsafes += 1
                    self.statustext(M.MAV_SEVERITY_WARNING,
                                    f"GUIDED: no setpoint for {self.params.bridge.setpoint_timeout_s:g} s, hold")
                tgt = None
        if tgt is None:
            return VelocitySetpoint(np.zeros(3))
        b = self.params.bridge
        pos = self.sim.d.qpos[0:3]
        if tgt.position_m is not None:
            v = guided.position_velocity(tgt.position_m, pos, b.position_p_gain_ps, b.max_speed_xy_mps,
                                         b.max_speed_z_mps, tgt.velocity_mps)
            if self.takeoff_z is not None and abs(pos[2] - self.takeoff_z) < TAKEOFF_DONE_M:
                self.takeoff_z = None
                self.statustext(M.MAV_SEVERITY_INFO, f"Takeoff complete at {pos[2] - self.home[2]:.2f} m")
        else:
            v = tgt.velocity_mps.copy()
        if tgt.yaw_rad is not None:
            return VelocitySetpoint(v, yaw_rad=float(tgt.yaw_rad))
        if tgt.yaw_rate_radps is not None:
            return VelocitySetpoint(v, yaw_rate_radps=float(tgt.yaw_rate_radps))
        return VelocitySetpoint(v)

    def _update_setpoint(self) -> None:
        if not self.armed:
            return
        b = self.params.bridge
        pos = self.sim.d.qpos[0:3]
        if self.behaviour == modes.GUIDED:
            sp = self._guided_setpoint()
        elif self.behaviour == modes.RTL:
            v, _ = guided.return_velocity(pos, self.home[:2], self._mode_anchor[2], b.position_p_gain_ps,
                                          b.max_speed_xy_mps, b.max_speed_z_mps)
            sp = VelocitySetpoint(v)
        elif self.behaviour == modes.LAND and self.on_water:  # hold the hull at the waterline
            sp = VelocitySetpoint(guided.position_velocity((*self._mode_anchor[:2], self.water_z), pos,
                                                           b.position_p_gain_ps, b.max_speed_xy_mps, b.land_speed_mps))
        elif self.behaviour == modes.LAND:
            sp = VelocitySetpoint(guided.land_velocity(pos, self._mode_anchor[:2], self.water_z, b.land_speed_mps,
                                                       b.position_p_gain_ps, b.max_speed_xy_mps))
        else:
            sp = VelocitySetpoint(np.zeros(3))
        if not np.isfinite(sp.velocity_mps).all():  # cannot happen; the last line of defence
            sp = VelocitySetpoint(np.zeros(3))
        self.setpoint = sp

    def _check_landed(self) -> None:
        """LAND ends on the water: touching it from the air (half the hull in), or reaching the
        surface from under water (the hull breaking it). A positively buoyant vehicle then stops
        its rotors and floats; one trimmed heavy (it would sink unpowered) stays armed and holds
        its hull at the waterline (landed_state ON_GROUND: landed on the water)."""
        if not (self.armed and self.behaviour == modes.LAND) or self.on_water:
            return
        frac = self.sim.submerged_fraction
        if (frac >= 0.5) if self._land_from_air else (frac <= 0.99):
            if self.sim.p.net_buoyancy_n > 0:
                self.disarm()
                self.statustext(M.MAV_SEVERITY_INFO, "LAND: on the water surface, disarmed, floating")
            else:
                self.on_water = True
                self.statustext(M.MAV_SEVERITY_INFO, "LAND: on the water surface, holding (heavy trim)")

    def prearm_failure(self) -> str | None:
        h = self.health()
        if self.behaviour in (modes.RTL, modes.LAND):
            return f"mode {self.mode_name} not armable"
        for name, text in (("position_fix", "no position fix"), ("imu", "no IMU data"),
                           ("attitude", "attitude not healthy"), ("battery", "battery low")):
            if not h[name]:
                return text
        return None

    def arm(self) -> None:
        if self.armed:
            return
        self.armed = True
        if not self.ever_armed:
            self.ever_armed = True
            self.sim.freeze(False)
        self.controller.reset()
        self.target = None
        self.takeoff_z = None
        self.failsafe = False
        self.setpoint = VelocitySetpoint(np.zeros(3))
        if self.behaviour == modes.GUIDED:
            self.lockstep.engage(self.t, self.clock.monotonic())
        self.statustext(M.MAV_SEVERITY_INFO, "Arming motors")

    def disarm(self) -> None:
        if not self.armed:
            return
        self.armed = False
        self.sim.set_controller(None)
        self.sim.set_rotor_command(np.zeros(4))
        self.target = None
        self.takeoff_z = None
        self.statustext(M.MAV_SEVERITY_INFO, "Disarming motors")

    def set_behaviour(self, req: modes.ModeRequest) -> None:
        changed = req.custom_mode != self.custom_mode
        self.behaviour, self.custom_mode = req.behaviour, req.custom_mode
        if changed:
            self.target = None
            self.takeoff_z = None
            self.failsafe = False
            self.lockstep.release()
            pos = self.sim.d.qpos[0:3].copy()
            self._mode_anchor = pos
            if self.behaviour == modes.RTL:  # return at RTL_ALT above home, or higher if already higher
                self._mode_anchor[2] = max(self.home[2] + self.params.bridge.rtl_altitude_m, float(pos[2]))
            self._land_from_air = bool(pos[2] >= self.water_z)
            self.on_water = False
            if self._guided_armed():
                self.lockstep.engage(self.t, self.clock.monotonic())
            self.statustext(M.MAV_SEVERITY_INFO, f"Mode {self.mode_name}")

    def _takeoff(self, altitude_m: float) -> int:
        if not self._guided_armed():
            self.statustext(M.MAV_SEVERITY_WARNING, "Takeoff refused: arm in GUIDED first")
            return M.MAV_RESULT_FAILED
        z = self.home[2] + altitude_m
        top = getattr(getattr(getattr(self.sim, "scenario", None), "tank", None), "top_z", math.inf)
        if not (math.isfinite(altitude_m) and altitude_m > 0 and z <= top - 0.3):
            self.statustext(M.MAV_SEVERITY_WARNING, f"Takeoff refused: altitude {altitude_m:g} m")
            return M.MAV_RESULT_DENIED
        pos = self.sim.d.qpos[0:3]
        self.target = GuidedTarget(None, np.array([pos[0], pos[1], z]), None, None, 0, False)
        self.target_t_s = self.t
        self.takeoff_z = z
        self.failsafe = False
        self.statustext(M.MAV_SEVERITY_INFO, f"Takeoff to {altitude_m:.2f} m")
        return M.MAV_RESULT_ACCEPTED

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
        src = msg.get_srcSystem(), msg.get_srcComponent()
        result = self._command(cmd, p, src)
        if result != M.MAV_RESULT_ACCEPTED:
            self.stats.rejected += 1
        self.mav.command_ack_send(cmd & 0xFFFF, result, 0, 0, src[0], src[1])
        if result == M.MAV_RESULT_ACCEPTED:
            self._after_command(cmd, p)

    def _command(self, cmd: int, p: list[float], src: tuple[int, int]) -> int:
        if cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] == 1.0:
                why = None if p[1] == FORCE_DISARM_MAGIC or self.armed else self.prearm_failure()
                if why is not None:
                    self.statustext(M.MAV_SEVERITY_CRITICAL, f"PreArm: {why}")
                    return M.MAV_RESULT_FAILED
                self.arm()
                return M.MAV_RESULT_ACCEPTED
            if p[0] == 0.0:
                if self.armed and self._airborne() and p[1] != FORCE_DISARM_MAGIC:
                    self.statustext(M.MAV_SEVERITY_WARNING, "Disarm refused: airborne (force: 21196)")
                    return M.MAV_RESULT_DENIED
                self.disarm()
                return M.MAV_RESULT_ACCEPTED
            return M.MAV_RESULT_DENIED
        if cmd == M.MAV_CMD_DO_SET_MODE:
            if not all(math.isfinite(v) for v in p[:3]):
                return M.MAV_RESULT_DENIED
            req = modes.decode_set_mode(p[0], p[1], p[2]) if max(abs(v) for v in p[:3]) < 2**32 else None
            if req is None:
                return M.MAV_RESULT_DENIED
            self.set_behaviour(req)
            return M.MAV_RESULT_ACCEPTED
        if cmd == M.MAV_CMD_NAV_TAKEOFF:
            return self._takeoff(p[6])
        if cmd == M.MAV_CMD_NAV_LAND:
            self.set_behaviour(modes.ModeRequest(modes.LAND, modes.COPTER_LAND))
            return M.MAV_RESULT_ACCEPTED
        if cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.set_behaviour(modes.ModeRequest(modes.RTL, modes.COPTER_RTL))
            return M.MAV_RESULT_ACCEPTED
        if cmd == LOCKSTEP_COMMAND:
            if p[0] not in (0.0, 1.0):
                return M.MAV_RESULT_DENIED
            return M.MAV_RESULT_ACCEPTED if self.lockstep.opt_in(src, p[0] == 1.0) else M.MAV_RESULT_DENIED
        if cmd == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            mid, interval = p[0], p[1]
            if not (math.isfinite(mid) and math.isfinite(interval)) or int(mid) != mid:
                return M.MAV_RESULT_DENIED
            mid = int(mid)
            if mid not in DEFAULT_RATES_HZ:
                return M.MAV_RESULT_UNSUPPORTED
            if interval == -1:
                self.intervals[mid] = 0
            elif interval == 0:
                self.intervals[mid] = self._ticks_of_hz(DEFAULT_RATES_HZ[mid])
            elif 0 < interval <= 1e9:
                self.intervals[mid] = self._ticks_of_us(interval)
            else:
                return M.MAV_RESULT_DENIED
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

    def _after_command(self, cmd: int, p: list[float]) -> None:
        """Replies that follow the ACK (the protocol's order)."""
        if cmd == M.MAV_CMD_GET_MESSAGE_INTERVAL:
            mid = int(p[0])
            n = self.intervals[mid]
            self.mav.message_interval_send(mid, int(round(n * self.dt * 1e6)) if n else -1)
        elif cmd == M.MAV_CMD_REQUEST_MESSAGE:
            mid = int(p[0])
            if mid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
                self._send_autopilot_version()
            else:
                self._send_stream(mid, forced=True)
        elif cmd == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._send_autopilot_version()

    def _h_set_mode(self, msg) -> None:
        if not self._for_us(msg.target_system):
            self.stats.foreign += 1
            return
        req = modes.decode_set_mode(msg.base_mode, msg.custom_mode, 0)
        src = msg.get_srcSystem(), msg.get_srcComponent()
        if req is None:
            self.stats.rejected += 1
            self.mav.command_ack_send(M.MAV_CMD_DO_SET_MODE, M.MAV_RESULT_DENIED, 0, 0, src[0], src[1])
            return
        self.set_behaviour(req)
        self.mav.command_ack_send(M.MAV_CMD_DO_SET_MODE, M.MAV_RESULT_ACCEPTED, 0, 0, src[0], src[1])

    def _h_set_position_target(self, msg) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            self.stats.foreign += 1
            return
        if not self._guided_armed():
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
        self.takeoff_z = None
        if self.failsafe:
            self.failsafe = False
            self.statustext(M.MAV_SEVERITY_INFO, "GUIDED: setpoints resumed")
        ls = self.lockstep
        before = ls.future_stamps
        ls.on_setpoint((msg.get_srcSystem(), msg.get_srcComponent()), tgt.stamp_ms, self.t, self.clock.monotonic())
        self.stats.lockstep_future_stamps += ls.future_stamps - before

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
                self.mav.param_value_send(HASH_CHECK.encode(), self.params.hash_value(), M.MAV_PARAM_TYPE_REAL32,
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
            self.statustext(M.MAV_SEVERITY_WARNING, reason[:50])
        self._send_param(idx)

    def _h_mission_request_list(self, msg) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            self.stats.foreign += 1
            return
        mtype = int(getattr(msg, "mission_type", 0))
        if mtype not in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY):
            self.stats.rejected += 1
            return
        src = msg.get_srcSystem(), msg.get_srcComponent()
        self.mav.mission_count_send(src[0], src[1], 0, mtype)

    def _h_timesync(self, msg) -> None:
        if int(msg.tc1) == 0:
            self.mav.timesync_send(int(self.t * 1e9), int(msg.ts1))

    _HANDLERS: dict = {}

    # -- sending ---------------------------------------------------------------------------
    def _send_param(self, idx: int) -> None:
        s = self.params.specs[idx]
        self.mav.param_value_send(s.name.encode(), self.params.value(idx), M.MAV_PARAM_TYPE_REAL32,
                                  len(self.params), idx)

    def _send_params(self) -> None:
        for _ in range(min(self.cfg.params_per_tick, len(self._param_queue))):
            self._send_param(self._param_queue.popleft())

    def _send_streams(self) -> None:
        n = self.stats.ticks
        for s in STREAMS:
            k = self.intervals.get(s.id, 0)
            if k and n % k == 0:  # the chunking lands on every due tick
                s.encode(self, False)
                self._sent_at[s.id] = n

    def _send_stream(self, mid: int, forced: bool = False) -> None:
        BY_ID[mid].encode(self, forced)

    def _send_autopilot_version(self) -> None:
        uid2 = [0] * 18
        self.mav.autopilot_version_send(CAPABILITIES, (0 << 24) | (1 << 16), 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                        0, 0, self.cfg.sysid, uid2)

    def heartbeat_msg(self):
        base = (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
                | M.MAV_MODE_FLAG_GUIDED_ENABLED)
        if self.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        status = M.MAV_STATE_CRITICAL if self.failsafe else M.MAV_STATE_ACTIVE if self.armed else M.MAV_STATE_STANDBY
        return self.mav.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base, self.custom_mode,
                                         status, 3)

    def sys_status_msg(self):
        ls = self.link.stats
        s = self.stats
        b = self.battery
        drop = int(10000 * ls.bad_datagrams / ls.datagrams) if ls.datagrams else 0
        return self.mav.sys_status_encode(_SENSORS, _SENSORS, self._health_bits(), 0, _sat16(round(b.voltage_v * 1e3)),
                                          int(round(b.current_a * 100)), int(round(100 * b.remaining)), _sat16(drop),
                                          _sat16(ls.bad_datagrams), _sat16(ls.bad_frames), _sat16(s.rejected),
                                          _sat16(s.handler_errors), _sat16(s.failsafes), 0, 0, 0)

    def send_position_target(self) -> None:
        sp = self.setpoint
        v = frames.enu_to_ned(sp.velocity_mps)
        mask = 0x0DC7
        yaw = yaw_rate = 0.0
        if not math.isnan(sp.yaw_rad):
            mask, yaw = 0x09C7, frames.yaw_enu_to_ned(sp.yaw_rad)
        elif not math.isnan(sp.yaw_rate_radps):
            mask, yaw_rate = 0x05C7, -sp.yaw_rate_radps
        self.mav.position_target_local_ned_send(telemetry.msec(self.t), M.MAV_FRAME_LOCAL_NED, mask, 0.0, 0.0, 0.0,
                                                float(v[0]), float(v[1]), float(v[2]), 0.0, 0.0, 0.0, yaw, yaw_rate)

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

__all__ = ["SitlAutopilot", "SitlConfig", "SitlStats"]
