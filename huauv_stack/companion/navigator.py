"""The companion's navigator: one mission over one VehicleLink (huauv fly, the demo and the SITL
bench all fly this class; docs/design.md has the data flow).

It connects, waits for the autopilot's HEARTBEAT, asks for the telemetry it needs
(SET_MESSAGE_INTERVAL), lets its EKF converge on the pad, sets GUIDED (OFFBOARD on PX4), arms,
opts in to lockstep where the autopilot offers it (the SITL; VehicleLink.enable_lockstep), and
then every 0.2 s of *vehicle* time (the telemetry's time_boot_ms, so lockstep SITL runs and
real vehicles look the same to it):

    telemetry -> controllers.measurements messages -> EKF (huauv_stack.companion.ekf) -> relative target
    OBSTACLE_DISTANCE -> the 20 ranges;  + the previous action  -> the 26-d observation
    policy.act(obs) -> (forward, vertical, yaw change) -> VehicleLink.send_body_velocity (FLU;
    the link encodes SET_POSITION_TARGET_LOCAL_NED, MAV_FRAME_BODY_NED) with the yaw change,
    stamped with the vehicle time it answers. The yaw change goes as a body-frame yaw (type_mask
    0x09C7), which the autopilot adds to its yaw target (ArduPilot's relative yaw), exactly what
    the env does with the controller's yaw reference, so a turn not finished within a step is
    carried on; with --yaw rate it goes as a yaw rate change / 0.2 s (0x05C7). The yaw limits
    (the controller's CTL_*_YAWR_MAX, the bridge's GUID_YAWR_MAX) are the action's 1.25 rad/s.

The supervisor (huauv_stack/companion/supervisor.py, docs/supervisor.md; on by default, --no-supervisor
turns it off) sits between the policy and the setpoint: it hands the vehicle to the BBA when the
policy's output is invalid or late, the EKF's position covariance is too large, a range says a
collision is imminent or the telemetry is stale, and back with hysteresis; when telemetry stops
for `link_lost_s` during the flight it streams its failsafe setpoints (unstamped, every 0.2 s of
wall time): hold, then surface. The navigator gives up after --link-timeout (default 3 s; 30 s
with the supervisor, whose failsafe flies meanwhile). The current mode is in the progress line,
every switch and its reasons in the log and in the summary JSON ("supervisor").

The observation uses nothing but MAVLink telemetry through the EKF. LOCAL_POSITION_NED (the
autopilot's own estimate; ground truth on the SITL) only paces the steps and is logged beside
the EKF for the report. The mission ends on arrival (EKF distance < 0.5 m), on a range below
0.5 m (the task's collision rule), after the step limit, or when the link goes stale; on any
exit, Ctrl-C included, the vehicle is put in hold (LOITER) and disarmed if the autopilot allows
it (in water or landed; in the air it stays in hold). A tlog of the whole session is written.

Imports neither mujoco, torch nor anything of sim or learn (the import-rule test holds it).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from huauv_stack.companion import observation as ob
from huauv_stack.companion.bba import NavContext
from huauv_stack.companion.ekf.filter import RelativeEkf
from huauv_stack.companion.ekf.params import EkfParams
from huauv_stack.companion.loader import NavPolicy

FAILSAFE_GIVEUP_S = 30.0  # with the supervisor: wall seconds of silence before the navigator gives up

NEEDED_STREAMS_HZ = {  # message id -> rate the navigator asks for (vehicle time)
    30: 50.0,  # ATTITUDE
    32: 50.0,  # LOCAL_POSITION_NED
    105: 50.0,  # HIGHRES_IMU
    24: 10.0,  # GPS_RAW_INT
    124: 2.0,  # GPS2_RAW
    29: 50.0,  # SCALED_PRESSURE
    137: 50.0,  # SCALED_PRESSURE2
    330: 5.0,  # OBSTACLE_DISTANCE
}



@dataclass
class MissionResult:
    outcome: str = "aborted"  # arrived | collision | timeout | link_lost | refused | aborted | policy_fault
    steps: int = 0
    t_air_s: float = 0.0
    t_water_s: float = 0.0
    final_distance_ekf_m: float = math.nan
    final_distance_autopilot_m: float = math.nan
    max_ekf_error_m: float = 0.0  # |EKF - LOCAL_POSITION_NED| (the estimate's error on the SITL)
    wall_s: float = 0.0
    fly_wall_s: float = 0.0  # wall time of the stepping loop alone
    vehicle_s: float = 0.0
    policy: str = ""
    target: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    failsafe_setpoints: int = 0  # setpoints the supervisor's lost-link failsafe sent
    supervisor: dict = field(default_factory=lambda: {"enabled": False})


class Navigator:
    """One mission over one VehicleLink. `run()` returns a MissionResult; `trace` holds per-step
    rows (vehicle time, EKF xyz, autopilot xyz, action, min range)."""

    def __init__(self, vehicle, policy: NavPolicy, target, water_z: float = 0.0, noise: str = "tank",
                 yaw_mode: str = "angle", max_steps: int = 500, pad_s: float = 1.0, link_timeout_s: float = 3.0,
                 log=None, progress=None, disarm_on_exit: bool = True, supervisor=None):
        self.v = vehicle
        self.policy = policy
        self.target = np.asarray(target, float)
        self.water_z = float(water_z)
        self.ekf = RelativeEkf(EkfParams.from_profile(noise, water_z_m=self.water_z))
        self.yaw_mode = yaw_mode
        self.max_steps = max_steps
        self.pad_s = pad_s
        self.link_timeout_s = link_timeout_s
        self.log = log or (lambda s: None)
        self.progress = progress or (lambda s: None)
        self.disarm_on_exit = disarm_on_exit
        self.supervisor = supervisor  # huauv_stack.companion.supervisor.SupervisedPolicy or None
        self._flying = False
        self._sup_wall = time.monotonic()
        self.trace: list[list[float]] = []
        self.result = MissionResult(policy=policy.spec, target=self.target.tolist())

    # -- helpers ---------------------------------------------------------------------------
    def _feed_ekf(self) -> None:
        self.ekf.process_all(self.v.drain_measurements())

    def _autopilot_pos(self) -> np.ndarray | None:
        return self.v.position_enu_m()

    def _wait_time(self, t_s: float) -> None:
        """Poll until LOCAL_POSITION_NED reaches vehicle time t_s; raise on a stale link. In flight
        with the supervisor, a silence over its link_lost_s runs the failsafe meanwhile."""
        v = self.v
        last_rx = time.monotonic()
        failsafe = self._flying and self.supervisor is not None
        giveup = max(self.link_timeout_s, FAILSAFE_GIVEUP_S) if failsafe else self.link_timeout_s
        next_tick = -math.inf
        while True:
            t_pos = v.position_time_s()
            if t_pos is not None and t_pos >= t_s - 1e-6:
                return
            if v.poll(0.05):
                last_rx = time.monotonic()
                continue
            now = time.monotonic()
            if failsafe and now - last_rx > self.supervisor.sup.p.link_lost_s and now >= next_tick:
                next_tick = now + ob.STEP_S
                self._failsafe_tick(now - last_rx)
            if now - last_rx > giveup:
                raise TimeoutError("telemetry stopped")

    def _failsafe_tick(self, silent_s: float) -> None:
        """No telemetry: the supervisor's failsafe setpoint (hold or surface), unstamped."""
        now = time.monotonic()
        action = self.supervisor.failsafe(silent_s, now - self._sup_wall)
        self._sup_wall = now
        cmd = ob.scale_action(action)
        if self.yaw_mode == "angle":
            self.v.send_body_velocity(cmd.forward_mps, 0.0, cmd.vertical_mps, yaw_change_rad=0.0)
        else:
            self.v.send_body_velocity(cmd.forward_mps, 0.0, cmd.vertical_mps, yaw_rate_radps=0.0)
        self.result.failsafe_setpoints += 1

    # -- the mission -----------------------------------------------------------------------
    def run(self) -> MissionResult:
        r = self.result
        wall0 = time.monotonic()
        try:
            self._prepare()
            self._fly()
        except TimeoutError as err:
            r.outcome = "link_lost"
            r.notes.append(str(err))
            self.log(f"link lost: {err}")
        except ob.ActionError as err:  # without the supervisor a bad action ends the mission
            r.outcome = "policy_fault"
            r.notes.append(str(err))
            self.log(f"policy fault: {err}: holding")
        except KeyboardInterrupt:
            r.outcome = "aborted"
            r.notes.append("interrupted")
            self.log("interrupted: holding")
            raise
        finally:
            self._flying = False
            r.wall_s = round(time.monotonic() - wall0, 3)
            if self.supervisor is not None:
                r.supervisor = self.supervisor.summary()
            self._safe_exit()
        return r

    def _prepare(self) -> None:
        v = self.v
        for mid, hz in NEEDED_STREAMS_HZ.items():
            try:
                res = v.set_message_interval(mid, hz)
            except TimeoutError:
                res = None
            if res != 0:
                self.result.notes.append(f"stream {mid}: SET_MESSAGE_INTERVAL result {res}")
        self._wait_time(0.0)
        t0 = v.vehicle_time_s
        self.log(f"telemetry flowing at vehicle time {t0:.2f} s; letting the EKF converge for {self.pad_s:g} s")
        deadline = time.monotonic() + max(30.0, 10 * self.pad_s)
        while True:
            self._wait_time(v.vehicle_time_s + 0.1)
            self._feed_ekf()
            ready = self.ekf.initialized and self.ekf.have_attitude and v.ranges is not None
            if ready and v.vehicle_time_s >= t0 + self.pad_s:
                break
            if time.monotonic() > deadline:
                what = [n for n, ok in (("a position fix", self.ekf.initialized), ("ATTITUDE", self.ekf.have_attitude),
                                        ("OBSTACLE_DISTANCE", v.ranges is not None)) if not ok]
                raise TimeoutError(f"no {', '.join(what)} from the autopilot")
        try:  # lockstep where the autopilot offers it (the SITL); a real vehicle refuses, fine
            res = v.enable_lockstep()
        except TimeoutError:
            res = None
        self.log("lockstep: on" if res == 0 else f"lockstep: not offered (MAV_RESULT {res})")
        res = v.set_mode("GUIDED")
        if res != 0:
            self.result.outcome = "refused"
            raise TimeoutError(f"GUIDED refused (MAV_RESULT {res})")
        res = v.arm()
        if res != 0:
            self.result.outcome = "refused"
            raise TimeoutError(f"arming refused (MAV_RESULT {res})")
        self.log("GUIDED, armed")

    def _fly(self) -> None:
        v, r = self.v, self.result
        if self.supervisor is not None:
            self.supervisor.reset()
        else:
            self.policy.reset()
        prev_action = np.zeros(ob.ACT_DIM)
        self._wait_time(v.vehicle_time_s)
        t_start = v.position_time_s()
        t = t_start
        wall_start = time.monotonic()
        self._flying = True
        for step in range(self.max_steps + 1):
            self._wait_time(t)
            t = v.position_time_s()  # the instant we answer
            self._feed_ekf()
            self.ekf.predict_to(t)
            pos, yaw = self.ekf.position, self.ekf.yaw
            ranges, kind, t_r = v.ranges
            vals = ob.target_values(pos, yaw, self.target)
            obs = ob.build_observation(ranges, prev_action, vals)
            ap = self._autopilot_pos()
            dist_ap = float(np.linalg.norm(self.target - ap)) if ap is not None else math.nan
            err = float(np.linalg.norm(pos - ap)) if ap is not None else math.nan
            r.max_ekf_error_m = max(r.max_ekf_error_m, err if math.isfinite(err) else 0.0)
            r.final_distance_ekf_m, r.final_distance_autopilot_m = float(vals[0]), dist_ap
            r.steps, r.vehicle_s = step, round(t - t_start, 3)
            r.fly_wall_s = round(time.monotonic() - wall_start, 3)
            min_range = float(np.min(ranges))
            if vals[0] < ob.ARRIVAL_M:
                r.outcome = "arrived"
            elif min_range < ob.COLLISION_RANGE_M:
                r.outcome = "collision"
            elif step >= self.max_steps:
                r.outcome = "timeout"
            medium = "air" if (ap[2] if ap is not None else pos[2]) >= self.water_z else "water"
            mode = f"  {self.supervisor.mode.value:7s}" if self.supervisor is not None else ""
            self.progress(f"step {step:3d}  t {t - t_start:6.1f} s  dist {vals[0]:5.2f} m  "
                          f"ekf ({pos[0]:5.2f}, {pos[1]:5.2f}, {pos[2]:5.2f})  {medium:5s} {kind:5s} "
                          f"min range {min_range:4.2f} m{mode}")
            if r.outcome in ("arrived", "collision", "timeout"):
                self.trace.append([t, *pos, *(ap if ap is not None else [math.nan] * 3), 0, 0, 0, min_range])
                return
            context = NavContext(kind, float(pos[2] - self.water_z))
            if self.supervisor is not None:
                # staleness: the oldest input of this observation (ranges, IMU), in vehicle time
                age = max(t - t_r, t - self.ekf.last_imu_t_s, 0.0)
                action = self.supervisor.act(obs, context, self.ekf.position_cov, age, ob.STEP_S)
                self._sup_wall = time.monotonic()
            else:
                action = np.asarray(self.policy.act(obs, context), float)
            cmd = ob.scale_action(action)
            fwd, up = cmd.forward_mps, cmd.vertical_mps
            if self.yaw_mode == "angle":  # in the body frame a yaw is relative to the heading
                v.send_body_velocity(fwd, 0.0, up, yaw_change_rad=cmd.yaw_change_rad, stamp_s=t)
            else:
                v.send_body_velocity(fwd, 0.0, up, yaw_rate_radps=cmd.yaw_rate_radps, stamp_s=t)
            self.trace.append([t, *pos, *(ap if ap is not None else [math.nan] * 3), *action, min_range])
            prev_action = action
            if medium == "air":
                r.t_air_s += ob.STEP_S
            else:
                r.t_water_s += ob.STEP_S
            t = t + ob.STEP_S

    def _safe_exit(self) -> None:
        v = self.v
        try:
            if v.heartbeat is None:
                return
            res = v.set_mode("LOITER")
            self.log(f"exit: hold (LOITER) -> MAV_RESULT {res}")
            if self.disarm_on_exit:
                res = v.disarm()
                self.log("exit: disarmed" if res == 0 else "exit: disarm refused (airborne): holding")
        except (TimeoutError, OSError) as err:
            self.log(f"exit: {err}")


