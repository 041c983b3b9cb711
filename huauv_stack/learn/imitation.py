"""Learning from a demonstrator (the behaviour-based navigator) on top of any of the four
algorithms: the `[imitation]` table of a `huauv train --config` file.

Three pieces, each off by default (then training is the plain algorithm):
- demonstrations (`--demos N`): N demonstrator episodes before training. The executed action
  is the demonstrator's plus Gaussian noise of std `action_noise` (DART, Laskey et al. 2017:
  the noise shows the learner states slightly off the demonstrator's path, labelled with the
  action that recovers from them). The executed transitions go to the replay buffer; the
  demonstrator's own (noise-free) actions go to a second, labelled buffer.
- behaviour cloning: `bc_steps` actor gradient steps on the labelled buffer before the RL
  phase, and during it a BC term in the actor loss, TD3+BC style (Fujimoto and Gu 2021):
      actor loss = q_weight * (RL actor loss) / mean|Q| + bc_weight * mean ||pi(s) - a_demo||^2
  (or the absolute error, `bc_loss = "l1"`)
  The RL term keeps its algorithm's form (TD3's -Q, SAC's alpha log pi - Q); dividing by the
  batch's mean |Q| makes the weights independent of the reward scale.
- `dagger`: during the RL phase the demonstrator also runs beside the learner, on the
  learner's own observations, and every state the learner visits is stored in the labelled
  buffer with the demonstrator's action for it (DAgger, Ross et al. 2011, with the learner
  always in control). The learner so learns to recover from its own mistakes.

The copycat problem (de Haan et al. 2019, Wen et al. 2020): the observation holds the previous
action, and a demonstrator's next action is almost always its previous one. A cloned learner then
learns "keep doing what you did" and ignores the ranges, so it never stops for an obstacle.
The demonstrator itself never reads the previous action. `scramble_features` replaces those
features with uniform noise in every BC input, so the clone must read the ranges and the target.
The RL updates, and the policy at run time, see the real observation.

The demonstrator reads the observation plus what any vehicle knows about itself (its
altitude and which range sensor is live, see huauv_stack.companion.bba.NavContext); the learner reads
the 26-d observation only. Demonstrations come from the training env (env1 and procedural
scenarios), never from an evaluation scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from controllers.beams import beam_angles_rad
from controllers.rotation import wrap_pi
from huauv_stack.companion import observation as ob
from huauv_stack.companion.bba import BBA, BBA_VARIANTS, NavContext, make_bba
from huauv_stack.learn.agents.common import BC_NORMS, require_at_least
from huauv_stack.learn.env import nav_context
from huauv_stack.learn.map_teacher import MAP_TEACHERS, MapTeacher, TeacherPose, teacher_pose

# every variant name in companion/bba.py, and the map teachers (huauv_stack/learn/map_teacher.py:
# they plan over the scenario's map, in training only)
DEMONSTRATORS = (*BBA_VARIANTS, *MAP_TEACHERS)


@dataclass(frozen=True)
class ImitationConfig:
    demonstrator: str = "bba"  # "bba" (the paper's baseline), "bba-glide" (descends on the way) or
    # "bba-glide-late" (flies level until within 2 m of a target far below) or "bba-glide-wide"
    # (bba-glide-late looking for a free way 0.75 m to each side, not 0.65 m: the bundled recipe's)
    action_noise: float = 0.0  # std of the Gaussian noise on the demonstrator's executed action (policy units)
    bc_steps: int = 0  # actor-only behaviour-cloning gradient steps before the RL phase
    bc_steps_per_episode: int = 0  # actor-only BC steps after every RL-phase episode (DAgger rounds)
    bc_weight: float = 0.0  # weight of the BC term in the actor loss during the RL phase (0: none)
    q_weight: float = 2.5  # weight of the normalised RL term when bc_weight > 0 (TD3+BC's alpha)
    dagger: bool = False  # label the learner's own states with the demonstrator's action
    # observation features replaced by uniform noise in the BC input (the navigation task's
    # previous action is 20, 21, 22): see "the copycat problem" in the module docstring
    scramble_features: tuple[int, ...] = ()
    # the BC action error: "mse" (squared, the conditional mean of the labels) or "l1" (absolute,
    # their conditional median: at a near-tie of left and right turns, the majority's side)
    bc_loss: str = "mse"
    # > 0: every labelled state also goes to the labelled buffer once more with its heading error
    # to the target moved by U(-j, j) rad and the demonstrator's action for that copy (relabelled
    # copies; see `relabelled_copies`)
    heading_jitter_rad: float = 0.0
    # > 0: every labelled state also goes to the labelled buffer as seen after a yaw in place by
    # k beams (k uniform in -K..K, not 0), with the demonstrator's action for that view
    rotation_beams: int = 0
    # > 0: a labelled state at a tie of sides (`side_tie`: turned one beam either way, the
    # demonstrator turns in place at the full rate to opposite sides) also goes to the labelled
    # buffer as seen after every yaw in place of 1..K beams each way, each with the demonstrator's
    # action (docs/agents.md, "Ties of sides")
    tie_beams: int = 0

    def check(self) -> None:
        if self.demonstrator not in DEMONSTRATORS:
            raise ValueError(f"demonstrator must be one of {DEMONSTRATORS}, got {self.demonstrator!r}")
        require_at_least(self, 0, "bc_steps", "bc_steps_per_episode", "rotation_beams", "tie_beams")
        if self.bc_loss not in BC_NORMS:
            raise ValueError(f"bc_loss must be one of {BC_NORMS}, got {self.bc_loss!r}")
        if self.demonstrator in MAP_TEACHERS and self.heading_jitter_rad > 0.0:
            raise ValueError("heading_jitter_rad needs an observation-only demonstrator: the map teacher "
                             "reads the true pose, which a moved heading error does not change")
        if not 0.0 <= self.heading_jitter_rad <= math.pi:
            raise ValueError(f"heading_jitter_rad must be in [0, pi], got {self.heading_jitter_rad}")
        for k in ("action_noise", "bc_weight", "q_weight"):
            if not getattr(self, k) >= 0.0:
                raise ValueError(f"{k} must be >= 0, got {getattr(self, k)}")

    @property
    def labelled(self) -> bool:
        """Whether the run keeps a labelled buffer (anything but plain demonstrations)."""
        return self.bc_steps > 0 or self.bc_steps_per_episode > 0 or self.bc_weight > 0.0 or self.dagger

    @property
    def copies(self) -> bool:
        """Whether labelled states get relabelled copies (`relabelled_copies`)."""
        return self.heading_jitter_rad > 0.0 or self.rotation_beams > 0 or self.tie_beams > 0


def make_demonstrator(name: str) -> BBA | MapTeacher:
    if name not in DEMONSTRATORS:
        raise ValueError(f"demonstrator must be one of {DEMONSTRATORS}, got {name!r}")
    return MapTeacher(MAP_TEACHERS[name]) if name in MAP_TEACHERS else make_bba(name)


def demonstrator_input(expert: BBA | MapTeacher, env, info: dict) -> NavContext | TeacherPose:
    """What `expert.act` reads beside the observation at this step of a huauv/Nav-v0 env: a BBA
    the vehicle's own facts (NavContext), the map teacher the true pose (TeacherPose)."""
    return teacher_pose(env, info) if isinstance(expert, MapTeacher) else nav_context(env, info)


def noisy(action: np.ndarray, std: float, rng: np.random.Generator) -> np.ndarray:
    if std <= 0.0:
        return action
    return np.clip(action + rng.normal(0.0, std, action.shape), -1.0, 1.0).astype(np.float32)


COPY_EPISODE_OFFSET = 1 << 40  # episode ids of relabelled copies: the source episode's id + this
COPY_STREAM = 11  # last word of the copies' RNG seed


def relabelled_copies(demonstrator: BBA | MapTeacher, states: list[tuple[np.ndarray, NavContext | TeacherPose]],
                      imit: ImitationConfig, seed: int, episode: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(observation, label) copies of one episode's labelled states, each labelled with the
    demonstrator's fresh answer for the copy: with `heading_jitter_rad`, one per state with its
    heading error moved by U(-j, j) (wrapped); with `rotation_beams` K, one per state as seen
    with the vehicle yawed in place by k beams, k uniform in -K..K without 0 (`rotated`).

    Why: where a wall stands between the vehicle and a target nearly straight ahead, the
    demonstrator turns to the side of the cheaper free direction and, once turning, commits: the
    turn brings that side's gap nearer the heading. A student that reads the heading error more
    than the gaps fits the demonstrator's jump with a zero, and at that heading error it stops
    turning and hovers (docs/agents.md, "The median of split labels"). Jittered copies show where
    the side changes with the heading error for the same ranges; rotated copies show the labels
    along the turn itself, the direction in which the student's answer decides whether it
    commits. With `tie_beams` K, a state at a tie of sides (`side_tie`) comes back 2K times more,
    turned by 1..K beams each way: the labels across the step, where a student that sits on it
    hovers. The draws depend on (seed, episode) only, so a resumed run makes the same copies."""
    rng = np.random.default_rng([int(seed), int(episode), COPY_STREAM])
    out = []
    for obs, ctx in states:
        if imit.heading_jitter_rad > 0.0:
            moved = np.array(obs, np.float32, copy=True)
            j = imit.heading_jitter_rad
            moved[ob.HEADING_INDEX] = wrap_pi(float(moved[ob.HEADING_INDEX]) + rng.uniform(-j, j))
            demonstrator.reset()
            out.append((moved, demonstrator.act(moved, ctx)))
        if imit.rotation_beams > 0:
            k = int(rng.integers(1, imit.rotation_beams + 1)) * (1 if rng.random() < 0.5 else -1)
            out.append(turned_label(demonstrator, obs, ctx, k))
        if imit.tie_beams > 0:
            near = [turned_label(demonstrator, obs, ctx, k) for k in (-1, 1)]  # the tie test's views, kept
            if _tie_yaws(near) is not None:
                out += near + [turned_label(demonstrator, obs, ctx, b * side)
                               for b in range(2, imit.tie_beams + 1) for side in (-1, 1)]
    return out


def turned_label(demonstrator: BBA | MapTeacher, obs: np.ndarray, ctx: NavContext | TeacherPose,
                 beams: int) -> tuple[np.ndarray, np.ndarray]:
    """The view after a yaw in place by `beams` (`rotated`) and the demonstrator's fresh action for it."""
    turned = rotated(obs, ctx.range_sensor, beams)
    demonstrator.reset()
    return turned, demonstrator.act(turned, _turned(ctx, beams))


def side_tie(demonstrator: BBA | MapTeacher, obs: np.ndarray,
             ctx: NavContext | TeacherPose) -> tuple[float, float] | None:
    """The demonstrator's yaw changes (rad, + left) on the views one beam to the right and one
    to the left, where it turns in place at the full rate to opposite sides there: a tie of
    sides, the step in its answer that a smooth student must rise across, not sit on (its own
    turn commits it: the side it turns to gets cheaper). None where it is no tie."""
    return _tie_yaws([turned_label(demonstrator, obs, ctx, k) for k in (-1, 1)])


def _tie_yaws(near: list[tuple[np.ndarray, np.ndarray]]) -> tuple[float, float] | None:
    """side_tie on the (view, label) pairs one beam to the right and one to the left."""
    yaws = [ob.scale_action(label).yaw_change_rad for _, label in near]
    full = ob.MAX_YAW_STEP_RAD - 1e-6
    if min(abs(y) for y in yaws) >= full and yaws[0] * yaws[1] < 0:
        return yaws[0], yaws[1]
    return None


def _beam_spacing_rad(sensor: str) -> float:
    ang = beam_angles_rad(sensor)
    return float(ang[-1] - ang[0]) / (len(ang) - 1)


def _turned(ctx: NavContext | TeacherPose, beams: int) -> NavContext | TeacherPose:
    """The demonstrator's input after a yaw in place by `beams` beam spacings (positive: left):
    a BBA's is the same, the map teacher's pose turns with the vehicle."""
    if isinstance(ctx, TeacherPose):
        return replace(ctx, yaw_rad=ctx.yaw_rad + beams * _beam_spacing_rad(ctx.range_sensor))
    return ctx


def rotated(obs: np.ndarray, sensor: str, beams: int) -> np.ndarray:
    """The observation as seen after yawing in place by `beams` beam spacings (positive: left):
    the ranges move `beams` places toward the right end of the ring (beam angles increase to the
    left), the beams that come in at the ring's edge repeat its last reading, and the heading
    error falls by the same angle (wrapped). Distance and elevation are unchanged."""
    spacing = _beam_spacing_rad(sensor)
    out = np.array(obs, np.float32, copy=True)
    r = np.asarray(obs[: ob.N_RANGES], np.float32)
    idx = np.clip(np.arange(ob.N_RANGES) + beams, 0, ob.N_RANGES - 1)
    out[: ob.N_RANGES] = r[idx]
    out[ob.HEADING_INDEX] = wrap_pi(float(obs[ob.HEADING_INDEX]) - beams * spacing)
    return out
