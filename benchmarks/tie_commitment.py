"""Does a student commit where its teacher's choice of side is a tie? (issue 16)

A gliding teacher that cannot go on turns in place at the full 0.25 rad toward the cheaper free
direction, and its own turn makes that side cheaper still, so it never turns back: along a yaw
in place its choice is a step from one side to the other. A memoryless student fits that step
with a smooth curve. If its curve rises across the step as the teacher's does (turned one beam
left it turns left, one beam right it turns right), the tie pushes it away and it goes on; if it
is flat or falls, a turn brings it back and it can sit there, the hover docs/agents.md traces
("A teacher without the crawl").

This flies the teacher over a suite (eval mode, wind, EKF, trial i seeded reset(seed = seed *
100003 + i)) and keeps its *tie states*: steps where the teacher, asked on the view after a yaw
in place by one beam to the right and to the left, turns at the full rate to opposite sides
(huauv_stack/learn/imitation.py, `side_tie`). At each, every policy is asked on the same three views
(a fresh policy each time: one-step students have no memory), and its *commitment* is
(yaw(+1) - yaw(-1)) / (teacher(+1) - teacher(-1)): 1 for a copy of the teacher's step, 0 for no
answer to the turn, below 0 for a turn that brings it back (a trap).

    .venv/bin/python benchmarks/tie_commitment.py --policies P1,P2 [--teacher bba-glide-swift]
        [--suite validation | --scenario env2 --task water-air] [--trials-per-scenario 3] [--seed 1]
        [--ahead-m 1.5] [--workers 2] [--json FILE]

Reported only: on validation it asks whether a selection could see the fault, anywhere else it
explains one.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
from flights import add_flight_args, flight_cells, write_json  # noqa: E402

from controllers.beams import beam_angles_rad  # noqa: E402
from huauv_stack.companion import observation as ob  # noqa: E402
from huauv_stack.companion.bba import make_bba  # noqa: E402
from huauv_stack.companion.loader import PolicySpecError  # noqa: E402
from huauv_stack.learn.env import nav_context  # noqa: E402
from huauv_stack.learn.evaluation import fly_trial, keep_envs_of, load_nav_policy, trial_env, trial_map  # noqa: E402
from huauv_stack.learn.imitation import side_tie, turned_label  # noqa: E402

AHEAD_RAD = np.radians(15.0)  # the beams that count as straight ahead for --ahead-m


def blocked_ahead_m(obs: np.ndarray, sensor: str) -> float:
    """The nearest range within 15 deg of the heading (m)."""
    ahead = np.abs(beam_angles_rad(sensor)) <= AHEAD_RAD
    return float(np.min(np.asarray(obs[: ob.N_RANGES])[ahead]))


def tie_states(job: tuple[str, str, str, int, float]) -> list[tuple[np.ndarray, object, tuple[float, float]]]:
    """The teacher's flight of one trial and its tie states (those with a range under ahead_m
    straight ahead): (observation, context, the teacher's yaw on the two turned views)."""
    teacher_name, scenario, task, trial_seed, ahead_m = job
    keep_envs_of(scenario)  # one scenario's envs at a time
    env = trial_env(scenario, task, "ekf")
    pilot, asked = make_bba(teacher_name), make_bba(teacher_name)
    ties = []

    def act(obs, info):
        ctx = nav_context(env, info)
        tie = side_tie(asked, obs, ctx)
        if tie is not None and blocked_ahead_m(obs, ctx.range_sensor) < ahead_m:
            ties.append((obs.copy(), ctx, tie))
        return pilot.act(obs, ctx)

    pilot.reset()
    fly_trial(env, act, trial_seed)
    return ties


def commitments(policy, ties) -> np.ndarray:
    out = []
    for obs, ctx, (t_right, t_left) in ties:
        y_right, y_left = (ob.scale_action(turned_label(policy, obs, ctx, k)[1]).yaw_change_rad for k in (-1, 1))
        out.append((y_left - y_right) / (t_left - t_right))
    return np.array(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policies", required=True, help="comma-separated policy specs")
    ap.add_argument("--teacher", default="bba-glide-swift")
    add_flight_args(ap, trials_per_scenario=3, seed=1)
    ap.add_argument("--ahead-m", type=float, default=float("inf"),
                    help="only ties with a range under this straight ahead (a face across the way)")
    args = ap.parse_args(argv)
    if not args.ahead_m > 0:
        ap.error(f"--ahead-m must be > 0, got {args.ahead_m}")
    specs = [p.strip() for p in args.policies.split(",") if p.strip()]
    try:
        make_bba(args.teacher)
        policies = {p: load_nav_policy(p) for p in specs}
    except (PolicySpecError, ValueError, KeyError) as err:
        ap.error(str(err))
    t0 = time.time()
    where, cells = flight_cells(ap, args)
    with trial_map(args.workers) as tmap:
        ties = [s for trial in tmap(tie_states, [(args.teacher, *c, args.ahead_m) for c in cells]) for s in trial]
    print(f"# {where}; flown by {args.teacher}: {len(ties)} tie states (a range under {args.ahead_m} m ahead); "
          f"commitment: the policy's yaw difference between the views one beam left and right, over the "
          f"teacher's (1: the teacher's step, <= 0: a trap)")
    print(f"{'policy':70s} {'mean':>6s} {'median':>6s} {'traps':>6s} {'share':>6s}")
    out = {"flights": where, "teacher": args.teacher, "ahead_m": args.ahead_m, "tie_states": len(ties),
           "policies": {}}
    for spec, policy in policies.items():
        c = commitments(policy, ties)
        traps = int(np.sum(c <= 0.0))
        row = {"mean": float(np.mean(c)) if len(c) else None, "median": float(np.median(c)) if len(c) else None,
               "traps": traps, "trap_share": traps / len(c) if len(c) else None}
        out["policies"][spec] = row
        if len(c):
            print(f"{spec:70s} {row['mean']:6.3f} {row['median']:6.3f} {traps:6d} {row['trap_share']:6.3f}", flush=True)
        else:
            print(f"{spec:70s} {'-':>6s} {'-':>6s} {0:6d} {'-':>6s}")
    print(f"# {time.time() - t0:.0f} s wall")
    write_json(args.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
