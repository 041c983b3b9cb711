"""The supervisor: who flies the vehicle this step, the learned policy or the BBA, and the lost-
link failsafe. PX4-style: the decisions are pure logic (`Supervisor.step`, a function of the
sequence of `Health` inputs: no clock, no I/O, no policy calls) under thin glue
(`SupervisedPolicy`: runs the policy timed, catches what it raises, asks the BBA, logs).

Modes:
  policy   the learned policy flies (its action, checked and clipped to [-1, 1]);
  bba      the behaviour-based algorithm (huauv_stack.companion.bba) flies;
  hold     lost link: zero velocity, heading kept;
  surface  lost link, after holding `lost_hold_s`: climb at `surface_climb_mps` until the
           height above the water, dead-reckoned, reaches `surface_altitude_m`; then hold there.
           In air (or with the height unknown) the failsafe only holds. The dead reckoning starts
           from the last estimated height plus the last commanded vertical speed times the
           silence (the autopilot flies the last setpoint until the failsafe's first one) and
           adds the commanded climb; it ignores the vehicle's stopping and drift.

Checks, every step with an observation (a fault switches policy -> bba at once):
  policy_invalid      the policy raised, or its output is not a finite (3,) vector in [-1, 1];
  policy_late         the policy took longer than `policy_deadline_s` (wall time);
  uncertainty         sqrt(trace) of the estimate's position covariance > `max_position_sigma_m`
                      (or the covariance is not finite);
  collision_imminent  the closest of the 20 ranges < `collision_floor_m`, or < `collision_range_m`
                      while closing in: at the closing speed (the closest range's fall per
                      second, fitted over the last `imminent_window_s`; the one-step fall,
                      smoothed, until one sensor's ranges span half of it) it reaches the
                      task's 0.5 m collision range within `collision_ttc_s`. Passing an
                      obstacle at 0.6-0.8 m without closing in is how the BBA (and its
                      students) fly by design (`BbaParams.corridor_half_m` 0.65 m), so
                      distance alone is no fault;
  link_stale          the telemetry the observation is built from is older than `link_stale_s`;
  no_progress         with `progress_window_s` > 0: the target (the observation's 3-D distance)
                      has come no nearer than its nearest so far less `progress_min_m` for
                      `progress_window_s`. A policy that hovers or circles under water flies out
                      the mission's 500 steps without any other check firing (the demo's time-out,
                      docs/supervisor.md "Progress"); the BBA takes it from there. The record is
                      kept whoever flies, so the policy gets the vehicle back only once the BBA
                      has brought the target nearer; a lost link stops its clock. Each hand-over
                      for it counts as a policy fault episode towards `max_policy_faults`.
And `link_age_s > link_lost_s` (no telemetry at all) starts the failsafe from any mode.

Hysteresis: back from bba to policy only when every check has been clear for `recover_s`, where
clear is stricter than "no fault" on the estimate: the position sigma below
`position_sigma_clear_m`; and the closest range above `collision_clear_m`, or above
`handback_range_m` with twice `collision_ttc_s` to go and no imminent fault. With
`handback_window_s` > 0 the closing speed of that test is fitted over the window (least squares;
the one-step speed reads 2 cm of range noise as 0.1 m/s) and every range of the window must be
above `handback_range_m`: more of the flight to the policy, but a policy handed the vehicle at
0.6 m beside an obstacle can steer into it faster than the floor can take it back
(docs/supervisor.md). A policy that faults (invalid, late, or handed over for no_progress) in
`max_policy_faults` separate episodes is latched off for the rest of the mission. When the link
comes back after a failsafe, the BBA flies first (and the policy after `recover_s` clear).

Every switch is recorded (`Supervisor.switches`: step, time, from, to, reasons). `step` is the
navigation step (a tick with an observation; a failsafe tick counts as the step it waits for),
`t_s` the sum of the ticks' dt_s.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import asdict, dataclass
from enum import StrEnum

import numpy as np

from controllers.parameters import describe, param, validate, with_overrides
from huauv_stack.companion import observation as ob


@dataclass(frozen=True)
class SupervisorParams:
    """Each parameter with its unit, default, min and max (PX4-style); `describe()` lists them."""

    policy_deadline_s: float = param(0.1, "s", 0.001, 0.2, "the policy must answer within this wall time")
    max_position_sigma_m: float = param(
        1.0, "m", 0.05, 10.0, "sqrt(trace(P_pos)) above this: the estimate is too uncertain for the policy")
    position_sigma_clear_m: float = param(0.5, "m", 0.01, 10.0, "sqrt(trace(P_pos)) below this counts as clear")
    collision_floor_m: float = param(
        0.6, "m", 0.5, 5.0, "closest range below this: collision imminent (the task's collision is 0.5 m)")
    collision_range_m: float = param(
        0.8, "m", 0.5, 5.0, "closest range below this and closing in faster than collision_ttc_s allows: imminent")
    collision_ttc_s: float = param(
        1.5, "s", 0.0, 30.0, "imminent when the closing speed would bring the closest range to 0.5 m within this "
        "(0: distance alone)")
    collision_clear_m: float = param(1.1, "m", 0.5, 10.0, "closest range above this counts as clear")
    handback_range_m: float = param(
        0.8, "m", 0.5, 10.0, "back to the policy below collision_clear_m: every closest range of the last "
        "handback_window_s above this (and collision_floor_m), and twice collision_ttc_s to go")
    handback_window_s: float = param(
        0.0, "s", 0.0, 10.0, "> 0: the hand-back judges the closing speed over this window (least squares) "
        "and not the imminent faults; 0: the one-step speed of collision_imminent, and no imminent fault")
    imminent_window_s: float = param(
        2.0, "s", 0.0, 10.0, "> 0: collision_imminent's closing speed is fitted over this window (least squares) "
        "once one sensor's ranges span half of it; 0: the one-step speed, smoothed")
    link_stale_s: float = param(0.6, "s", 0.05, 10.0, "telemetry older than this: stale, the BBA flies")
    link_lost_s: float = param(1.5, "s", 0.1, 60.0, "no telemetry for this long: lost link failsafe")
    lost_hold_s: float = param(2.0, "s", 0.0, 120.0, "on a lost link, hold this long before surfacing")
    surface_climb_mps: float = param(0.25, "m/s", 0.05, ob.MAX_VERTICAL_MPS, "climb speed when surfacing")
    surface_altitude_m: float = param(
        0.5, "m", 0.0, 3.0, "surface until this height above the water (dead-reckoned), then hold")
    recover_s: float = param(2.0, "s", 0.0, 60.0, "every check clear this long before the policy flies again")
    max_policy_faults: int = param(3, "count", 1, 1000, "policy fault episodes after which it stays off")
    progress_window_s: float = param(
        0.0, "s", 0.0, 100.0, "> 0: the target must come progress_min_m nearer than its nearest so far within "
        "this long, else no_progress (the BBA flies); 0: no progress check")
    progress_min_m: float = param(0.25, "m", 0.01, 5.0, "what counts as progress toward the target")

    def __post_init__(self) -> None:
        validate(self)
        pairs = (("position_sigma_clear_m", "max_position_sigma_m"), ("collision_floor_m", "collision_range_m"),
                 ("collision_range_m", "collision_clear_m"), ("handback_range_m", "collision_clear_m"),
                 ("link_stale_s", "link_lost_s"))
        for low, high in pairs:
            if not getattr(self, low) <= getattr(self, high):
                raise ValueError(f"supervisor parameters: {low} ({getattr(self, low)}) must be <= {high} "
                                 f"({getattr(self, high)})")

    @classmethod
    def describe(cls) -> list[dict]:
        return describe(cls)

    def with_overrides(self, items: list[str]) -> SupervisorParams:
        """A copy with NAME=VALUE overrides (ValueError naming a bad name or value)."""
        return with_overrides(self, items)

    @classmethod
    def from_cli(cls, items) -> SupervisorParams:
        """The defaults with `--supervisor-param NAME=VALUE` overrides; a UserError naming the flag
        and the fault (huauv fly, huauv demo and huauv eval --supervised say it alike)."""
        from huauv_stack.errors import UserError

        try:
            return cls().with_overrides(list(items))
        except ValueError as err:
            raise UserError(f"--supervisor-param: {err}") from None


class Mode(StrEnum):
    POLICY = "policy"
    BBA = "bba"
    HOLD = "hold"
    SURFACE = "surface"


@dataclass(frozen=True)
class Health:
    """What the supervisor knows at one step."""

    dt_s: float  # time since the previous step (s)
    action: np.ndarray | None = None  # the policy's output (None: it raised or was not asked)
    error: str = ""  # what the policy raised, if it did
    latency_s: float = 0.0  # wall time the policy took (s)
    position_cov: np.ndarray | None = None  # (3, 3) position covariance of the estimate (None: not known)
    min_range_m: float = math.inf  # closest of the 20 ranges (m)
    link_age_s: float = 0.0  # age of the newest telemetry the step is built from (s)
    altitude_m: float = math.nan  # estimated height above the water surface (m; negative: depth)
    policy_asked: bool = True  # False: no new observation this step (the policy was not run)
    range_sensor: str = ""  # the sensor the ranges come from ("lidar" in air, "sonar" underwater)
    target_m: float = math.nan  # 3-D distance to the target (m), as the observation has it


@dataclass(frozen=True)
class Decision:
    mode: Mode
    # policy units; None in bba mode (the glue asks the BBA) and on a tick without an observation
    # outside the failsafe (nothing new to fly: the last setpoint stands)
    action: np.ndarray | None
    faults: tuple[str, ...] = ()  # the checks that fired this step


@dataclass(frozen=True)
class Switch:
    step: int
    t_s: float
    from_mode: str
    to_mode: str
    reasons: tuple[str, ...]

    def as_dict(self) -> dict:
        return {"step": self.step, "t_s": round(self.t_s, 3), "from": self.from_mode, "to": self.to_mode,
                "reasons": list(self.reasons)}

    def __str__(self) -> str:
        return f"t {self.t_s:6.1f} s step {self.step}: {self.from_mode} -> {self.to_mode}: {'; '.join(self.reasons)}"


HOLD_ACTION = ob.unscale_command(ob.VelocityCommand(0.0, 0.0, 0.0)).astype(np.float32)


def surface_action(climb_mps: float) -> np.ndarray:
    return ob.unscale_command(ob.VelocityCommand(0.0, climb_mps, 0.0)).astype(np.float32)


def position_sigma_m(cov) -> float:
    """sqrt(trace) of a (3, 3) position covariance; nan if it is not finite, 0 if None."""
    if cov is None:
        return 0.0
    c = np.asarray(cov, float)
    if c.shape != (3, 3) or not np.all(np.isfinite(c)):
        return math.nan
    return math.sqrt(max(float(np.trace(c)), 0.0))


def _fmt(a: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.3g}" for x in a) + "]"


def check_action(action, error: str = "") -> tuple[str | None, np.ndarray | None]:
    """(fault text or None, the action clipped to [-1, 1])."""
    if action is None:
        return f"policy_invalid: {error or 'no output'}", None
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as err:
        return f"policy_invalid: not numbers ({err})", None
    if a.shape != (ob.ACT_DIM,):
        return f"policy_invalid: shape {a.shape}, not ({ob.ACT_DIM},)", None
    if not np.all(np.isfinite(a)):
        return f"policy_invalid: not finite {_fmt(a)}", None
    if np.any(np.abs(a) > 1.0 + 1e-6):
        return f"policy_invalid: outside [-1, 1] {_fmt(a)}", None
    return None, np.clip(a, -1.0, 1.0).astype(np.float32)


class Supervisor:
    """The pure decision logic. `step(Health) -> Decision` once per navigation step (and, on a
    lost link, once per failsafe tick with policy_asked=False)."""

    def __init__(self, params: SupervisorParams | None = None, have_policy: bool = True):
        self.p = params if params is not None else SupervisorParams()
        self.have_policy = bool(have_policy)
        self.reset()

    def reset(self) -> None:
        self.mode = Mode.POLICY if self.have_policy else Mode.BBA
        self.t_s = 0.0
        self.steps = 0  # ticks
        self.nav_steps = 0  # ticks with an observation
        self.switches: list[Switch] = []
        self.notes: list[str] = []  # events that are not switches (the policy latched off)
        self.steps_in_mode: Counter[str] = Counter()
        self.fault_steps: Counter[str] = Counter()
        self.policy_faults = 0  # separate episodes of invalid or late output
        self.latched = False
        self._policy_faulty = False
        self._clear_since: float | None = None
        self._lost_at: float | None = None
        self._alt_est = math.nan
        self._surfaced = False
        self._last_altitude = math.nan
        self._last_vertical_mps = 0.0
        self._last_range_m = math.nan
        self._last_sensor = ""
        self.closing_mps = 0.0  # the closest range's smoothed fall per second (> 0: closing in)
        self._recent: list[tuple[float, float]] = []  # (t_s, closest range) over the last handback_window_s, one sensor
        self.nearest_target_m = math.inf  # the target's nearest distance so far, in progress_min_m steps
        self._nearer_at_s = 0.0  # when it last came progress_min_m nearer (the progress clock)

    # -- transitions -----------------------------------------------------------------------
    def _switch(self, to: Mode, reasons) -> None:
        if to != self.mode:
            self.switches.append(Switch(self._step_index, self.t_s, self.mode.value, to.value, tuple(reasons)))
            self.mode = to
            self._clear_since = None  # a clear run counts from the mode it clears

    def step(self, h: Health) -> Decision:
        """Step k (0-based) is at t_s = the sum of dt_s of steps 1..k (the first dt_s is ignored)."""
        p = self.p
        if self.steps:
            self.t_s += max(float(h.dt_s), 0.0)
        self.steps += 1
        if h.policy_asked:
            self.nav_steps += 1
            self._last_altitude = float(h.altitude_m)
        self._step_index = self.nav_steps - 1 if h.policy_asked else self.nav_steps
        if h.link_age_s > p.link_lost_s:
            d = self._lost(h)
        else:
            d = self._nominal(h)
        self.steps_in_mode[d.mode.value] += 1
        for f in d.faults:
            self.fault_steps[f.split(":", 1)[0]] += 1
        return d

    def _lost(self, h: Health) -> Decision:
        p = self.p
        reason = f"link_lost: no telemetry for {h.link_age_s:.1f} s > {p.link_lost_s:g} s"
        if self.mode not in (Mode.HOLD, Mode.SURFACE):
            self._lost_at = self.t_s
            self._alt_est = self._last_altitude + self._last_vertical_mps * max(float(h.link_age_s), 0.0)
            self._surfaced = False
            height = "height unknown" if math.isnan(self._alt_est) else f"last height {self._alt_est:.2f} m"
            self._switch(Mode.HOLD, (reason, f"holding {p.lost_hold_s:g} s ({height})"))
        elif self.mode == Mode.SURFACE:
            self._alt_est += p.surface_climb_mps * max(float(h.dt_s), 0.0)  # the climb commanded since the last tick
            if self._alt_est >= p.surface_altitude_m:
                self._surfaced = True
                self._switch(Mode.HOLD, (f"surfaced: dead-reckoned height {self._alt_est:.2f} m", "holding"))
        if (self.mode == Mode.HOLD and not self._surfaced and self.t_s - self._lost_at >= p.lost_hold_s - 1e-9
                and math.isfinite(self._alt_est) and self._alt_est < p.surface_altitude_m):
            self._switch(Mode.SURFACE, (f"link still lost after holding {p.lost_hold_s:g} s",
                                        f"surfacing from {self._alt_est:.2f} m at {p.surface_climb_mps:g} m/s"))
        self._clear_since = None
        self._nearer_at_s = self.t_s  # no progress is asked of a vehicle holding for its link
        action = surface_action(p.surface_climb_mps) if self.mode == Mode.SURFACE else HOLD_ACTION
        self.commanded(action)
        return Decision(self.mode, action.copy(), (reason,))

    def commanded(self, action) -> None:
        """What was finally sent this tick (the glue reports the BBA's action): for the dead reckoning."""
        try:
            self._last_vertical_mps = ob.scale_action(action).vertical_mps
        except ob.ActionError:
            self._last_vertical_mps = 0.0

    def _nominal(self, h: Health) -> Decision:
        p = self.p
        faults: list[str] = []
        action = None
        policy_fault = None
        if self.have_policy and not self.latched and h.policy_asked:
            policy_fault, action = check_action(h.action, h.error)
            if policy_fault is None and h.latency_s > p.policy_deadline_s:
                policy_fault = f"policy_late: {h.latency_s * 1e3:.0f} ms > {p.policy_deadline_s * 1e3:.0f} ms"
            if policy_fault:
                faults.append(policy_fault)
                if not self._policy_faulty:
                    self.policy_faults += 1
            self._policy_faulty = policy_fault is not None
        sigma = position_sigma_m(h.position_cov)
        if not sigma <= p.max_position_sigma_m:
            faults.append(f"uncertainty: position sigma {sigma:.2f} m > {p.max_position_sigma_m:g} m"
                          if math.isfinite(sigma) else "uncertainty: position covariance not finite")
        if h.policy_asked:
            self._track_closing(h)
        collision = self._collision(h.min_range_m)
        if collision:
            faults.append(collision)
        if h.link_age_s > p.link_stale_s:
            faults.append(f"link_stale: telemetry {h.link_age_s:.2f} s old > {p.link_stale_s:g} s")
        stalled = self._no_progress(h)
        if stalled:
            faults.append(stalled)
            if self.mode == Mode.POLICY:
                self.policy_faults += 1  # a stall is a policy fault episode: the latch counts it

        if self.mode in (Mode.HOLD, Mode.SURFACE):
            self._switch(Mode.BBA, (f"link restored after {self.t_s - self._lost_at:.1f} s",))
            self._clear_since = None
        if self.have_policy and not self.latched and self.policy_faults >= p.max_policy_faults:
            self.latched = True
            self.notes.append(f"t {self.t_s:6.1f} s step {self._step_index}: policy latched off after "
                              f"{self.policy_faults} faults")
            self._switch(Mode.BBA, (*faults, f"policy latched off after {self.policy_faults} faults"))
        if self.mode == Mode.POLICY and faults:
            self._switch(Mode.BBA, faults)
        elif self.mode == Mode.BBA and self.have_policy and not self.latched:
            # hysteresis on both: closer than collision_clear_m the way back needs handback_range_m
            # and twice the time to collision that would have made it imminent. handback_window_s
            # > 0: at the closing speed fitted over that window, every range of it above
            # handback_range_m (the one-step speed reads the noise of the ranges the BBA itself
            # flies by as motion); 0: the one-step speed and no imminent fault.
            # collision_ttc_s 0: distance alone, the rule before the time to collision
            r = h.min_range_m
            if p.handback_window_s > 0.0:
                closing, ranges = self.window_closing_mps(), [x for _, x in self._recent]
                blocking = [f for f in faults if f != collision]
            else:
                closing, ranges, blocking = self.closing_mps, [r], faults
            ttc = self.time_to_collision_s(r, closing)
            room = r >= p.collision_clear_m or (
                p.collision_ttc_s > 0.0 and bool(ranges)
                and min(ranges) >= max(p.handback_range_m, p.collision_floor_m)
                and ttc >= 2 * p.collision_ttc_s)
            clear = not blocking and h.policy_asked and sigma <= p.position_sigma_clear_m and room
            if not clear:
                self._clear_since = None
            else:
                if self._clear_since is None:
                    self._clear_since = self.t_s
                if self.t_s - self._clear_since >= p.recover_s - 1e-9:
                    self._switch(Mode.POLICY, (f"every check clear for {p.recover_s:g} s",))
        return Decision(self.mode, action if self.mode == Mode.POLICY and h.policy_asked else None, tuple(faults))

    def _track_closing(self, h: Health) -> None:
        # half of each new step's fall rate: one noisy step (2 cm range noise over a 0.2 s step
        # is 0.1 m/s) moves the estimate half as much. A range that jumps down (an obstacle
        # turned into view) reads as a fast approach for a few steps: the safe side. At the
        # surface the ranges switch between the lidar and the forward sonar (270 vs 90 degrees
        # of view): that jump is not motion, and the estimate starts again from the new sensor.
        r = float(h.min_range_m)
        if h.range_sensor != self._last_sensor:
            self.closing_mps = 0.0
            self._recent = []
        elif math.isfinite(self._last_range_m) and math.isfinite(r) and h.dt_s > 0.0:
            self.closing_mps = 0.5 * self.closing_mps + 0.5 * (self._last_range_m - r) / float(h.dt_s)
        self._last_range_m, self._last_sensor = r, h.range_sensor
        if math.isfinite(r):
            self._recent.append((self.t_s, r))
        keep_s = max(self.p.handback_window_s, self.p.imminent_window_s)
        self._recent = [(t, x) for t, x in self._recent if self.t_s - t <= keep_s + 1e-9]

    def window_closing_mps(self, window_s: float | None = None) -> float:
        """The closest range's fall per second over the last window_s (default handback_window_s;
        least squares; 0 with fewer than 3 ranges). Over 10 steps the 2 cm range noise is a few
        mm/s, where the one-step estimate reads it as 0.1 m/s: a BBA following a wall at 0.65 m
        looks still, as it is."""
        w = self.p.handback_window_s if window_s is None else window_s
        recent = [(t, x) for t, x in self._recent if self.t_s - t <= w + 1e-9]
        if len(recent) < 3:
            return 0.0
        t, r = np.array(recent).T
        t = t - t.mean()
        return float(-(t @ (r - r.mean())) / (t @ t)) if t @ t > 0.0 else 0.0

    def time_to_collision_s(self, r: float, closing_mps: float | None = None) -> float:
        """Seconds until the closest range r reaches the 0.5 m collision range at closing_mps
        (default: the one-step smoothed closing speed)."""
        v = self.closing_mps if closing_mps is None else closing_mps
        return (r - ob.COLLISION_RANGE_M) / v if v > 0.0 else math.inf

    def _collision(self, r: float) -> str | None:
        p = self.p
        if r < p.collision_floor_m:
            return f"collision_imminent: closest range {r:.3f} m < {p.collision_floor_m:g} m"
        # imminent_window_s > 0: the fitted speed, which the range noise moves a few mm/s, where
        # the smoothed one-step speed reads it as 0.1 m/s (benchmarks/teacher_share.py). A fit of
        # three or four ranges is as noisy as the one-step speed: until the ranges of this sensor
        # span half the window (after a start or a sensor switch), the one-step speed it is
        v = self.closing_mps
        if p.imminent_window_s > 0.0 and self._recent and \
                self.t_s - self._recent[0][0] >= 0.5 * p.imminent_window_s - 1e-9:
            v = self.window_closing_mps(p.imminent_window_s)
        ttc = self.time_to_collision_s(r, v)
        if r < p.collision_range_m and ttc < p.collision_ttc_s:
            return (f"collision_imminent: closest range {r:.3f} m closing at {v:.2f} m/s, "
                    f"{ttc:.1f} s from {ob.COLLISION_RANGE_M:g} m < {p.collision_ttc_s:g} s")
        return None

    def _no_progress(self, h: Health) -> str | None:
        p = self.p
        r = float(h.target_m)
        if h.policy_asked and math.isfinite(r) and r <= self.nearest_target_m - p.progress_min_m:  # inf at first
            self.nearest_target_m, self._nearer_at_s = r, self.t_s
        stalled_s = self.t_s - self._nearer_at_s
        if p.progress_window_s > 0.0 and stalled_s > p.progress_window_s + 1e-9:
            return (f"no_progress: target {r:.2f} m away, not {p.progress_min_m:g} m nearer than "
                    f"{self.nearest_target_m:.2f} m for {stalled_s:.1f} s > {p.progress_window_s:g} s")
        return None

    def summary(self) -> dict:
        return {
            "enabled": True,
            "mode": self.mode.value,
            "switches": [s.as_dict() for s in self.switches],
            "steps_in_mode": dict(self.steps_in_mode),
            "fault_steps": dict(self.fault_steps),
            "policy_faults": self.policy_faults,
            "policy_latched": self.latched,
            "notes": list(self.notes),
            "params": asdict(self.p),
        }


# -- glue -------------------------------------------------------------------------------------


class SupervisedPolicy:
    """A learned policy (`primary`: reset() and act(obs), a numpy Policy or an OnnxPolicy) under
    the supervisor, with the BBA as fallback; primary None: the BBA alone (the failsafe still
    applies). `act` runs the policy every step (so that its history stays current and its
    recovery can be judged) and returns the action of whoever flies."""

    def __init__(self, primary, params: SupervisorParams | None = None, bba=None, log=None,
                 clock=time.perf_counter):
        from huauv_stack.companion.bba import BBA

        self.primary = primary
        self.bba = bba if bba is not None else BBA()
        self.sup = Supervisor(params, have_policy=primary is not None)
        self.log = log or (lambda text: None)
        self.clock = clock
        self._logged = self._noted = 0

    @property
    def mode(self) -> Mode:
        return self.sup.mode

    @property
    def switches(self) -> list[Switch]:
        return self.sup.switches

    def reset(self) -> None:
        if self.primary is not None:
            self.primary.reset()
        self.bba.reset()
        self.sup.reset()
        self._logged = self._noted = 0

    def _log_new(self) -> None:
        for s in self.sup.switches[self._logged:]:
            self.log(f"supervisor: {s}")
        for n in self.sup.notes[self._noted:]:
            self.log(f"supervisor: {n}")
        self._logged, self._noted = len(self.sup.switches), len(self.sup.notes)

    def act(self, obs, context, position_cov=None, link_age_s: float = 0.0, dt_s: float = ob.STEP_S) -> np.ndarray:
        """context: huauv_stack.companion.bba.NavContext (range sensor, height above the water)."""
        action, error, latency = None, "", 0.0
        if self.primary is not None and not self.sup.latched:
            t0 = self.clock()
            try:
                action = self.primary.act(obs)
            except Exception as err:  # a policy that raises is a policy fault, not a crash
                error = f"{type(err).__name__}: {err}"
            latency = self.clock() - t0
        x = np.asarray(obs)
        h = Health(dt_s, action, error, latency, position_cov, float(np.min(x[: ob.N_RANGES])),
                   float(link_age_s), float(context.altitude_m), range_sensor=context.range_sensor,
                   target_m=ob.target_distance_m(x))
        d = self.sup.step(h)
        self._log_new()
        a = self._bba(obs, context) if d.mode == Mode.BBA else d.action
        self.sup.commanded(a)
        return a

    def failsafe(self, link_age_s: float, dt_s: float) -> np.ndarray:
        """A tick without telemetry: the failsafe's action (hold or surface)."""
        d = self.sup.step(Health(dt_s, link_age_s=float(link_age_s), policy_asked=False))
        self._log_new()
        return d.action if d.action is not None else HOLD_ACTION.copy()

    def _bba(self, obs, context) -> np.ndarray:
        try:
            fault, a = check_action(self.bba.act(obs, context))
        except Exception as err:
            fault, a = f"bba raised {type(err).__name__}: {err}", None
        if a is None:
            self.log(f"supervisor: BBA output rejected ({fault}): holding")
            return HOLD_ACTION.copy()
        return a

    def summary(self) -> dict:
        return self.sup.summary()


# -- failure injection (PX4's `failure` command, for tests and drills) ------------------------

FAULT_KINDS = ("nan", "raise", "late", "range", "shape")


class FaultyPolicy:
    """Wraps a policy; from its `after`-th act() of an episode on (0-based: act number `after`
    is the first bad one) it fails the chosen way for `duration` steps (0: for ever):
    nan (outputs NaN), raise (raises RuntimeError), late (sleeps `late_s` and answers),
    range (outputs 5.0), shape (outputs 4 numbers)."""

    def __init__(self, inner, kind: str, after: int, duration: int = 0, late_s: float = 0.3):
        if kind not in FAULT_KINDS:
            raise ValueError(f"fault kind must be one of {', '.join(FAULT_KINDS)}, got {kind!r}")
        self.inner, self.kind, self.after, self.duration, self.late_s = inner, kind, int(after), int(duration), late_s
        self.calls = 0

    @classmethod
    def from_spec(cls, inner, spec: str) -> FaultyPolicy:
        """KIND@STEP or KIND@STEP+DURATION, e.g. nan@60, late@40+5."""
        kind, _, rest = spec.partition("@")
        step, _, dur = rest.partition("+")
        try:
            return cls(inner, kind.strip(), int(step), int(dur or 0))
        except ValueError as err:
            raise ValueError(f"fault {spec!r}: {err} (use KIND@STEP[+DURATION], KIND one of "
                             f"{', '.join(FAULT_KINDS)})") from None

    def reset(self) -> None:
        self.calls = 0
        self.inner.reset()

    def failing(self) -> bool:
        k = self.calls - 1
        return k >= self.after and (self.duration == 0 or k < self.after + self.duration)

    def act(self, obs):
        self.calls += 1
        a = self.inner.act(obs)
        if not self.failing():
            return a
        if self.kind == "nan":
            return np.full(ob.ACT_DIM, np.nan, np.float32)
        if self.kind == "raise":
            raise RuntimeError(f"injected fault at act {self.calls - 1}")
        if self.kind == "late":
            time.sleep(self.late_s)
            return a
        if self.kind == "range":
            return np.full(ob.ACT_DIM, 5.0, np.float32)
        return np.zeros(ob.ACT_DIM + 1, np.float32)
