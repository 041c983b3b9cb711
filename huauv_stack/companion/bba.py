"""Behaviour-based algorithm (BBA): the paper's classical baseline and our fallback navigator.

Written from the paper's description (the authors did not publish theirs; it adapts Marino et
al. 2016's minimalistic behaviour-based UAV navigation to a hybrid vehicle):
- go to goal: align the heading with the target bearing and go forward;
- avoid: when the corridor toward the goal (2 x `corridor_half_m` wide, `clear_m` long) holds a
  range return, follow the obstacle's contour, keeping it on one side at about `follow_m`, until
  the way to the goal is clear;
- medium change: change altitude or depth toward the target's. When the target is in the other
  medium, the horizontal leg is flown in air (the 270 deg LIDAR sees more than the 90 deg sonar)
  and the surface is crossed vertically: a vehicle in water first climbs out, a vehicle in air
  first flies to above the target and then descends.
It reads only what the learned policies read (the 26-d observation) plus what any vehicle knows
about itself: which range sensor is live and its altitude above the water surface (barometer or
depth sensor). Thresholds are parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from controllers.beams import beam_angles_rad
from controllers.rotation import wrap_pi
from huauv_stack.companion import observation as ob


@dataclass(frozen=True)
class NavContext:
    """Facts about the vehicle itself that the BBA uses beyond the observation."""

    range_sensor: str  # "lidar" (in air) or "sonar" (underwater)
    altitude_m: float  # height of the vehicle above the water surface (negative: depth)


@dataclass(frozen=True)
class BbaParams:
    follow_m: float = 1.0  # distance kept from the contour while following it; also the look-ahead
    clear_m: float = 1.8  # the way to the goal counts as clear when this much of it is free
    corridor_half_m: float = 0.65  # half width of the swept corridor (0.5 m collision range + margin)
    yaw_gain: float = 1.0  # yaw change per step = gain x heading error (clipped to 0.25 rad)
    vertical_gain: float = 0.8  # vertical speed = gain x altitude error (clipped to 0.25 m/s)
    align_deg: float = 25.0  # go forward only when the heading error is below this
    # horizontal distance that counts as "above the target". At 0.25 m the descent began on the
    # near side of the target and went down beside it: env2's target lies 0.65 m from a pipe
    # axis, and bba-glide touched the pipe in 8 of 20 descents (12/20 -> 19/20 at 0.1 m;
    # unchanged on the validation and train suites, docs/agents.md)
    over_target_m: float = 0.1
    approach_gain_ps: float = 0.8  # forward speed at most this x the horizontal distance left (1/s)
    surface_margin_m: float = 0.4  # climb this far above the surface before flying on
    # glide (off in the paper's BBA): vertical decisions from the observation alone, without
    # the altitude, so that a learner that sees only the observation can imitate them. Far
    # below the target (dz > climb_first_m): climb vertically first. Else fly a straight
    # glide to `above_target_m` over a target lower than that (to the target itself when it
    # is higher) and, once over the target, go straight down or up to it.
    glide: bool = False
    climb_first_m: float = 1.0
    above_target_m: float = 1.3
    # and no memory of the side it follows an obstacle on: each step it takes the free
    # direction with the least |deviation from the goal| + turn_cost x |turn from the heading|,
    # so the side it is already turned to stays the cheaper one
    turn_cost: float = 0.5
    # within this horizontal distance of the target, no turning: the heading error of a target
    # almost below is EKF noise, and a turn in place under water sweeps the sonar onto whatever
    # is beside the vehicle. It creeps toward a target ahead and closes the rest vertically
    # (arrival is 0.5 m in 3-D, so a target within 0.3 m beside it is reached that way)
    no_turn_m: float = 0.3
    # glide only: far above the target (dz < -above_target_m), fly level until within this
    # horizontal distance of it, then glide down. A glide begun from afar crosses the surface
    # short of a deep target and flies the rest under water, where the sonar sees 90 deg
    # against the LIDAR's 270 (docs/navigation.md, "bba-glide-late"); inf: glide from the start
    descend_within_m: float = math.inf
    # glide only: the cost of a free direction to the left (positive angle) over one to the
    # right, in rad of deviation, so that near-ties go to the right (a probe against td3-lstm's
    # hover in env2; docs/agents.md, "Why td3-lstm hovers in front of env2's half wall")
    turn_bias_rad: float = 0.0
    # glide only: directions free only in a corridor of this narrower half width are candidates
    # too, at squeeze_cost_rad more cost. A teacher that keeps a wide margin cannot pass a gap
    # narrower than its corridor and turns back from it, or in place until the step limit
    # (docs/navigation.md, "bba-glide-squeeze"); 0: off
    squeeze_half_m: float = 0.0
    squeeze_cost_rad: float = 0.5
    # glide only: on the level leg in air, climb this many metres per metre flown forward, up to
    # level_climb_cap_m above the target. A planar ring flown level cannot see a structure whose
    # top is between the hull's bottom (0.045 m below the centre) and the ring (0.075 m above):
    # the leading edge meets the hull unseen. Climbing at slope s, any top the hull will meet
    # was above the ring, its face in view, until 0.12 / s m before the edge: 0.6 m at 0.2,
    # beyond the 0.5 m collision range (docs/navigation.md, "bba-glide-climb"); 0: level
    level_climb_slope: float = 0.0
    level_climb_cap_m: float = math.inf
    # glide only: the largest half width of the corridor whose free length ahead sets the forward
    # speed (the direction's own corridor where that is narrower). A return beside the way (a
    # riser passed at 0.8 m) is inside a 0.75 m corridor ahead, so the speed drops to a crawl
    # though no forward motion brings it under the collision range; inf: the direction's corridor
    room_half_m: float = math.inf


class BBA:
    """Stateful (it remembers the contour it follows); `act` returns policy units in [-1, 1]."""

    name = "bba"

    def __init__(self, params: BbaParams = BbaParams()):
        self.p = params
        self._angles = {k: beam_angles_rad(k) for k in ("lidar", "sonar")}
        self.reset()

    def reset(self) -> None:
        self.following = 0  # 0: go to goal; +1: contour on the left; -1: on the right

    def act(self, obs: np.ndarray, context: NavContext | None = None) -> np.ndarray:
        p = self.p
        ranges = np.asarray(obs[: ob.N_RANGES], float)
        dist, heading_err, elev = (float(v) for v in obs[23:26])
        sensor = context.range_sensor if context else "lidar"
        alt = context.altitude_m if context else 1.0
        horiz = dist * math.cos(elev)
        dz = dist * math.sin(elev)
        target_alt = alt + dz
        crossing = (alt >= 0.0) != (target_alt >= 0.0)

        vertical = float(np.clip(p.vertical_gain * dz, -ob.MAX_VERTICAL_MPS, ob.MAX_VERTICAL_MPS))
        move_horizontally = True
        level = False
        if p.glide:
            vertical, move_horizontally, level = self._glide(dz, horiz)
        elif crossing and alt < 0.0:
            # in water, target in air: climb out vertically first
            vertical = ob.MAX_VERTICAL_MPS
            move_horizontally = False
        elif crossing and alt >= 0.0:
            if horiz > p.over_target_m:
                vmax = ob.MAX_VERTICAL_MPS
                vertical = float(np.clip(p.vertical_gain * (max(alt, p.surface_margin_m) - alt), -vmax, vmax))
            else:
                move_horizontally = False  # above the target: straight down through the surface
        elif alt >= 0.0 and alt < p.surface_margin_m and target_alt >= 0.0 and horiz > p.over_target_m:
            vertical = max(vertical, 0.15)  # just out of the water: gain height before moving on

        forward, yaw_change = 0.0, float(np.clip(p.yaw_gain * heading_err, -ob.MAX_YAW_STEP_RAD, ob.MAX_YAW_STEP_RAD))
        if move_horizontally and horiz > 0.05:
            forward, yaw_change = self._horizontal(ranges, self._angles[sensor], heading_err, horiz)
            if level and sensor == "lidar":
                vertical = p.level_climb_slope * forward  # a slope: no climb while turning in place
            # over the last metre, slow with the distance left: the vehicle (which now makes its
            # full 0.25 m/s in water too) stops at the target instead of past it
            forward = min(forward, p.approach_gain_ps * horiz)
            if horiz < p.no_turn_m:
                ahead = math.cos(heading_err)
                room = _free_length(ranges, self._angles[sensor], 0.0, p.corridor_half_m) > p.follow_m - 0.3
                forward = p.approach_gain_ps * horiz * ahead if ahead > 0.0 and room else 0.0
                yaw_change = 0.0
        else:
            self.following = 0
            # A vertical manoeuvre (climbing out, or going straight down over the target) needs no
            # heading, and a turn in place costs: underwater it sweeps the sonar's 90 deg cone onto
            # structures beside the vehicle (the task counts a range under 0.5 m as a collision),
            # and over a target almost straight below, the heading error is noise. Hold the heading.
            yaw_change = 0.0
        cmd = ob.VelocityCommand(forward_mps=forward, vertical_mps=vertical, yaw_change_rad=yaw_change)
        return ob.unscale_command(cmd).astype(np.float32)

    def _glide(self, dz: float, horiz: float) -> tuple[float, bool, bool]:
        """(vertical speed in m/s, whether to move horizontally, whether this is the level leg
        below level_climb_cap_m over the target, where the climb applies) of the glide variant."""
        p, vmax = self.p, ob.MAX_VERTICAL_MPS
        if dz > p.climb_first_m:
            return vmax, False, False
        if horiz <= p.over_target_m:
            return float(np.clip(p.vertical_gain * dz, -vmax, vmax)), False, False
        if dz < -p.above_target_m and horiz > p.descend_within_m:
            return 0.0, True, -dz < p.level_climb_cap_m
        aim = dz + p.above_target_m if dz < -p.above_target_m else dz
        return float(np.clip(aim * ob.MAX_FORWARD_MPS / (horiz - p.over_target_m), -vmax, vmax)), True, False

    def _horizontal(self, r: np.ndarray, ang: np.ndarray, heading_err: float, horiz: float):
        """Steer for the goal; when its corridor is blocked, follow the contour: take the free
        direction nearest the goal on the side chosen when the obstacle was met."""
        p = self.p
        goal_clear = _corridor_clear(r, ang, heading_err, min(p.clear_m, horiz + 0.3), p.corridor_half_m)
        if goal_clear:
            self.following = 0
            direction = heading_err
        else:
            lo, hi = float(ang[0]), float(ang[-1])
            cands = np.radians(np.arange(-180.0, 180.0, 5.0))
            cands = cands[(cands >= lo) & (cands <= hi)]
            free = np.array([_corridor_clear(r, ang, c, p.follow_m + 0.3, p.corridor_half_m) for c in cands])
            dev = np.array([wrap_pi(c - heading_err) for c in cands])
            if p.glide:  # memoryless: the free direction that costs least to reach and deviates least
                cost = np.abs(dev) + p.turn_cost * np.abs(cands) + p.turn_bias_rad * (cands > 0.0)
                half = np.full(cands.shape, p.corridor_half_m)
                if 0.0 < p.squeeze_half_m < p.corridor_half_m:
                    narrow = ~free  # only the directions the wide corridor rules out are looked at again
                    narrow[narrow] = [_corridor_clear(r, ang, c, p.follow_m + 0.3, p.squeeze_half_m)
                                      for c in cands[narrow]]
                    cost, free = cost + p.squeeze_cost_rad * narrow, free | narrow
                    half[narrow] = p.squeeze_half_m
                if not free.any():
                    return 0.0, ob.MAX_YAW_STEP_RAD * (1.0 if heading_err >= 0.0 else -1.0)
                best = int(np.flatnonzero(free)[np.argmin(cost[free])])
                return self._speed_and_yaw(r, ang, float(cands[best]), float(half[best]))
            if self.following == 0 and free.any():
                self.following = 1 if dev[free][np.argmin(np.abs(dev[free]))] > 0 else -1
            side_ok = free & ((dev * self.following) >= 0)
            if side_ok.any():
                direction = float(cands[side_ok][np.argmin(np.abs(dev[side_ok]))])
            else:  # nothing free on our side within the field of view: turn that way in place
                return 0.0, ob.MAX_YAW_STEP_RAD * (self.following or 1)
        if p.glide:
            return self._speed_and_yaw(r, ang, direction, p.corridor_half_m)
        yaw = float(np.clip(p.yaw_gain * direction, -ob.MAX_YAW_STEP_RAD, ob.MAX_YAW_STEP_RAD))
        ahead_clear = _corridor_clear(r, ang, 0.0, p.follow_m, p.corridor_half_m)
        aligned = abs(direction) < math.radians(p.align_deg)
        return (ob.MAX_FORWARD_MPS if aligned and ahead_clear else 0.0), yaw

    def _speed_and_yaw(self, r: np.ndarray, ang: np.ndarray, direction: float,
                       half_width_m: float) -> tuple[float, float]:
        """bba-glide's forward speed, a smooth function of the alignment with `direction` and of
        the free length ahead in the corridor of 2 `half_width_m` (the BBA's stop/go without the
        steps), and its yaw change."""
        p = self.p
        yaw = float(np.clip(p.yaw_gain * direction, -ob.MAX_YAW_STEP_RAD, ob.MAX_YAW_STEP_RAD))
        # full speed within align_deg - 10 deg of the wanted direction, none beyond align_deg + 10
        align = float(np.clip((math.radians(p.align_deg + 10.0) - abs(direction)) / math.radians(20.0), 0.0, 1.0))
        # full speed with follow_m + 0.3 m free ahead, none with follow_m - 0.3 m
        free = _free_length(r, ang, 0.0, min(half_width_m, p.room_half_m))
        room = float(np.clip((free - p.follow_m + 0.3) / 0.6, 0.0, 1.0))
        return ob.MAX_FORWARD_MPS * align * room, yaw


# The navigators a policy spec or a demonstrator name can give: the paper's BBA and the
# observation-only variants that the learned policies are taught by (docs/navigation.md).
BBA_VARIANTS: dict[str, BbaParams] = {
    "bba": BbaParams(),
    "bba-glide": BbaParams(glide=True),
    "bba-glide-late": BbaParams(glide=True, descend_within_m=2.0),
    "bba-glide-near": BbaParams(glide=True, descend_within_m=2.0, follow_m=0.8),
    # the bundled recipe's demonstrator in sessions 14-20: bba-glide-late sweeping a corridor
    # 0.75 m wide on each side, not 0.65 m, so that its students pass obstacles above the
    # supervisor's 0.6 m floor (docs/navigation.md, docs/agents.md "A wider teacher")
    "bba-glide-wide": BbaParams(glide=True, descend_within_m=2.0, corridor_half_m=0.75),
    # a probe (session 16): bba-glide-wide preferring the right of two free directions of about
    # equal cost, so that its students learn one side: the largest of the biases swept that kept
    # it level on validation and within 0.3 s in env1 (210/240 and 29.06 s at 0, 210 and 29.34 at
    # 0.15, 209 and 31.34 at 0.3, 208 and 40.14 at 0.6; benchmarks/bba_descent_sweep.py --base
    # bba-glide-wide --param turn_bias_rad --trials-per-scenario 3)
    "bba-glide-right": BbaParams(glide=True, descend_within_m=2.0, corridor_half_m=0.75, turn_bias_rad=0.15),
    # the bundled recipe's demonstrator since session 21 (with rotated views, docs/agents.md
    # "Squeeze and rotated views together"); a probe in session 18: bba-glide-wide that also
    # takes directions free only in bba-glide-late's
    # 0.65 m corridor, at 0.5 rad more cost, so that it passes gaps of 1.3-1.5 m instead of turning
    # back or in place until the step limit. Validation (3 trials a scenario, of 240): 210 for
    # bba-glide-wide; 214 with squeeze_cost_rad 0.25, 1 and 7 (7: narrow only where nothing is free
    # wide), 216 with 0.5; env1 A-W 28.7-29.4 s against 29.06 (benchmarks/bba_descent_sweep.py
    # --base bba-glide-squeeze --param squeeze_cost_rad --values 0.25,0.5,1,7 --trials-per-scenario 3)
    "bba-glide-squeeze": BbaParams(glide=True, descend_within_m=2.0, corridor_half_m=0.75, squeeze_half_m=0.65),
    # a probe (session 19): bba-glide-squeeze keeping 0.85 m off where it can, so that its
    # students, who copy a teacher's margin less a few cm, keep the wide teacher's margin while
    # the squeeze still takes gaps of 1.3-1.7 m. Validation (3 trials a scenario, of 240): 215 at
    # 0.8, 216 at 0.85, as bba-glide-squeeze's 216 at 0.75; env1 A-W 30.12 and 30.78 s against
    # 29.40 (benchmarks/bba_descent_sweep.py --base bba-glide-squeeze --param corridor_half_m
    # --values 0.8,0.85 --trials-per-scenario 3)
    "bba-glide-roomy": BbaParams(glide=True, descend_within_m=2.0, corridor_half_m=0.85, squeeze_half_m=0.65),
    # a probe (session 22): bba-glide-squeeze climbing 0.2 m per metre on its level air leg, up to
    # 3.5 m above the target, so that its ring sees the tops it would otherwise meet unseen.
    # Validation (3 trials a scenario, of 240): 222 at evaluation seed 0 and 220 at seed 1 against
    # bba-glide-squeeze's 216 and 211; env1 A-W 29.78 s against 29.40 (benchmarks/bba_descent_sweep.py
    # --base bba-glide-squeeze --set level_climb_slope=0.2 --param level_climb_cap_m --values 3,3.5
    # --trials-per-scenario 3)
    "bba-glide-climb": BbaParams(glide=True, descend_within_m=2.0, corridor_half_m=0.75, squeeze_half_m=0.65,
                                 level_climb_slope=0.2, level_climb_cap_m=3.5),
    # a probe (session 24): bba-glide-climb without its crawls. Its speed was set by the free length
    # in the 0.75 m corridor, which holds a riser passed 0.8 m off (in env1 it took every other
    # step at a stop), and full speed needed the heading within 15 deg of the way. Here the speed
    # reads a 0.6 m corridor and full speed is within 35 deg. Validation (3 trials a scenario, of
    # 240, evaluation seed 0): 223 against bba-glide-climb's 222; env1 A-W 25.14 s against 29.78
    # (benchmarks/bba_descent_sweep.py --base bba-glide-climb --set room_half_m=0.6 --param
    # align_deg --values 25,45 --trials-per-scenario 3: 220 and 26.08 s at 25 deg). Gliding from
    # farther out is faster still and loses on validation: 212 at 3 m, 179 from the start
    # (--param descend_within_m --values 3,inf, with align_deg=45: 23.98 and 21.74 s)
    "bba-glide-swift": BbaParams(glide=True, descend_within_m=2.0, corridor_half_m=0.75, squeeze_half_m=0.65,
                                 level_climb_slope=0.2, level_climb_cap_m=3.5, room_half_m=0.6, align_deg=45.0),
}
# Teachers measured by a probe recipe (benchmarks/recipes/probe_*.toml) and not adopted, kept
# so that the probe's command runs again; not Table I rows. bba-glide-near follows contours
# 0.8 m off instead of 1 m: 217/240 on the validation suite (three trials per scenario) against
# bba-glide-late's 211/240, but its students scored lower (docs/agents.md, "A nearer teacher").
# bba-glide-right (session 16) is level with bba-glide-wide on validation, and its students
# scored lower (td3-lstm 218.0 of 260 over three seeds against 221.0; docs/agents.md, "Why
# td3-lstm hovers in front of env2's half wall"). bba-glide-squeeze (session 18) left this list
# in session 21, when with rotated views it became the bundled recipe's demonstrator.
# bba-glide-roomy (session 19) scores 212/240 at evaluation seed 1 against bba-glide-squeeze's 211,
# but its students came nearer, not farther (twice the arrivals inside 0.6 m) and scored lower at
# both evaluation seeds: td3-lstm 419.0 of 520 against 445.0, sac-lstm 418.7 against 432.7
# (docs/agents.md, "The squeeze with the wide margin kept").
# bba-glide-climb (session 22) flies 222 and 220 of 240 at evaluation seeds 0 and 1 against
# bba-glide-squeeze's 216 and 211, but its students scored 444.7 (td3-lstm) and 447.7 (sac-lstm) of
# 520 against 453.0 and 440.0 (docs/agents.md, "A climbing teacher").
# bba-glide-swift (session 24) is level with bba-glide-climb on validation (223 and 219 of 240) and
# 4.7 s faster in env1; three seeds of each LSTM student score 459.0 (td3-lstm) and 454.3
# (sac-lstm) of 520 against 453.0 and 440.0, which meets session 20's rule, and its MLP students
# gain 7 of 260 each; not adopted, because the protocol's td3-lstm pick hovers in front of env2's
# half wall (tests/test_bundled_env2.py; docs/agents.md, "A teacher without the crawl").
PROBE_VARIANTS = ("bba-glide-near", "bba-glide-right", "bba-glide-roomy", "bba-glide-climb", "bba-glide-swift")


VARIANT_SPEC = "a BBA_VARIANTS name or BASE@FIELD=VALUE[;FIELD=VALUE]"  # what variant_params reads


def variant_params(spec: str) -> BbaParams:
    """BbaParams of a BBA_VARIANTS name or of BASE@FIELD=VALUE[;FIELD=VALUE] (number fields of
    one variant changed, as the benchmarks sweep them); ValueError naming the fault."""
    base, _, changes = spec.partition("@")
    if base not in BBA_VARIANTS:
        raise ValueError(f"{spec!r}: no BBA variant {base!r} (choose from {', '.join(BBA_VARIANTS)})")
    params = BBA_VARIANTS[base]
    numeric = {f.name for f in fields(params) if f.type in ("float", float)}
    for change in filter(None, changes.split(";")):
        name, eq, value = change.partition("=")
        if not eq or name not in numeric:
            raise ValueError(f"{spec!r}: {change!r} is not FIELD=VALUE of a number field of BbaParams")
        try:
            params = replace(params, **{name: float(value)})
        except ValueError:
            raise ValueError(f"{spec!r}: {value!r} is not a number") from None
    return params


def make_bba(name: str) -> BBA:
    """A fresh navigator of one of BBA_VARIANTS; ValueError naming the choices otherwise."""
    if name not in BBA_VARIANTS:
        raise ValueError(f"no BBA variant {name!r} (choose from {', '.join(BBA_VARIANTS)})")
    return BBA(BBA_VARIANTS[name])


def _free_length(r: np.ndarray, ang: np.ndarray, direction: float, half_width: float) -> float:
    """Distance along `direction` to the nearest return inside the corridor of 2 `half_width`."""
    rel = ang - direction
    along = r * np.cos(rel)
    inside = (along > 0.0) & (np.abs(r * np.sin(rel)) < half_width)
    return float(along[inside].min()) if inside.any() else math.inf


def _corridor_clear(r: np.ndarray, ang: np.ndarray, direction: float, length: float, half_width: float) -> bool:
    """No range return inside the rectangle of `length` x 2 `half_width` along `direction`."""
    return _free_length(r, ang, direction, half_width) >= length
