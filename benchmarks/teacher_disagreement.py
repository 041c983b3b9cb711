"""What the teacher would have done where its student stalls (issue 16).

A student flies its trials as `huauv eval` flies them (eval mode, wind, EKF, trial i seeded
reset(seed = seed * 100003 + i)); at every step the teacher, a memoryless observation-only BBA, is
asked for its action on the student's own observation. A step is a *stall* when the student
commands less than 0.02 m/s forward, 0.05 m/s vertical and 0.05 rad of yaw. For each missed trial
it prints how the trial ended, its stalled steps, and what the teacher commands there: a turn in
place at the full 0.25 rad, to which side, and how often the side changes from step to step.

    .venv/bin/python benchmarks/teacher_disagreement.py --policy bundled:td3-lstm --scenario env2
        --task water-air [--teacher bba-glide-wide] [--trials 10] [--json FILE]

Reported only, on any scenario (env2 included): it explains a miss and chooses nothing.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from huauv_stack.companion import observation as ob  # noqa: E402
from huauv_stack.companion.bba import make_bba  # noqa: E402
from huauv_stack.learn.env import nav_context  # noqa: E402
from huauv_stack.learn.evaluation import TRIAL_SEED_STRIDE, fly_trial, load_nav_policy, trial_env  # noqa: E402

STALL_FORWARD_MPS, STALL_VERTICAL_MPS, STALL_YAW_RAD = 0.02, 0.05, 0.05
PROBE_HEADINGS = (-0.3, 0.3)  # heading errors (rad) the student's yaw is probed with at a stall
SWEEP_HEADINGS = np.linspace(-0.6, 0.6, 13)  # and the sweep printed for the first missed trial


def is_stall(command: ob.VelocityCommand) -> bool:
    """A command that moves the vehicle nowhere: under 0.02 m/s forward, 0.05 m/s vertical and
    0.05 rad of yaw (the teacher never commands one: where it cannot go on it turns at full rate)."""
    return (abs(command.forward_mps) < STALL_FORWARD_MPS and abs(command.vertical_mps) < STALL_VERTICAL_MPS
            and abs(command.yaw_change_rad) < STALL_YAW_RAD)


def fly(policy, teacher, env, trial_seed: int) -> dict:
    """One trial of the student with the teacher's action beside each of its steps."""
    policy.reset()
    teacher.reset()
    student, labels, seen = [], [], []

    def act(obs, info):
        ctx = nav_context(env, info)
        action = policy.act(obs, ctx)
        student.append(ob.scale_action(action))
        labels.append(ob.scale_action(teacher.act(obs, ctx)))
        seen.append((obs.copy(), ctx))
        return action

    flight = fly_trial(env, act, trial_seed)
    stalled = [i for i, c in enumerate(student) if is_stall(c)]
    turns = np.array([np.sign(labels[i].yaw_change_rad) for i in stalled
                      if abs(labels[i].yaw_change_rad) >= ob.MAX_YAW_STEP_RAD - 1e-6])
    probe = {}
    if stalled:  # the middle stalled step: what the student's yaw answers to there
        k = stalled[len(stalled) // 2]
        obs, ctx = seen[k]
        probe = {"probe_step": k, "heading_err_rad": float(obs[ob.HEADING_INDEX]),
                 "student_yaw_rad": student[k].yaw_change_rad, "teacher_yaw_rad": labels[k].yaw_change_rad}
        for h in PROBE_HEADINGS:
            probe[f"student_yaw_rad_at_heading_{h:+.1f}"] = yaw_at_heading(policy, obs, ctx, h)
        # the same observation over a range of heading errors: the student's smooth answer beside
        # the teacher's, whose choice of side jumps
        probe["heading_sweep"] = [[round(float(h), 2), yaw_at_heading(policy, obs, ctx, h),
                                   yaw_at_heading(teacher, obs, ctx, h)] for h in SWEEP_HEADINGS]
    return {
        "arrived": bool(flight.info["arrived"]),
        "end": flight.end,
        "steps": len(student),
        "stalled_steps": len(stalled),
        "teacher_full_turn_steps": int(len(turns)),  # of the stalled steps
        "teacher_turn_left_share": float(np.mean(turns > 0)) if len(turns) else None,
        "teacher_side_changes": int(np.sum(turns[1:] != turns[:-1])) if len(turns) > 1 else 0,
        **probe,
    }


def yaw_at_heading(policy, obs: np.ndarray, ctx, heading_err_rad: float) -> float:
    """A navigator's yaw change (rad) on `obs` with its heading error replaced, from a fresh
    state (a memoryless student's answer; a recurrent one answers as at an episode's start)."""
    changed = obs.copy()
    changed[ob.HEADING_INDEX] = heading_err_rad
    policy.reset()
    return ob.scale_action(policy.act(changed, ctx)).yaw_change_rad


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", required=True)
    ap.add_argument("--teacher", default="bba-glide-wide")
    ap.add_argument("--scenario", default="env2")
    ap.add_argument("--task", default="water-air")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    if args.trials < 1:
        ap.error(f"--trials must be >= 1, got {args.trials}")
    t0 = time.time()
    policy, teacher = load_nav_policy(args.policy), make_bba(args.teacher)
    env = trial_env(args.scenario, args.task, "ekf")
    trials = [fly(policy, teacher, env, args.seed * TRIAL_SEED_STRIDE + i) for i in range(args.trials)]
    print(f"# {args.policy} on {args.scenario} {args.task}, teacher {args.teacher}: "
          f"{sum(t['arrived'] for t in trials)}/{args.trials} arrived (EKF, evaluation seed {args.seed})")
    print(f"{'trial':>5s} {'end':45s} {'steps':>5s} {'stalled':>7s} {'teacher turns':>13s} {'left':>5s} {'flips':>5s}"
          f" {'heading':>7s} {'yaw':>6s} {'teacher':>7s} {'yaw@-0.3':>8s} {'yaw@+0.3':>8s}")
    for i, t in enumerate(trials):
        if t["arrived"]:
            continue
        left = "-" if t["teacher_turn_left_share"] is None else f"{t['teacher_turn_left_share']:.2f}"
        probe = ("" if "probe_step" not in t else
                 f" {t['heading_err_rad']:7.2f} {t['student_yaw_rad']:6.3f} {t['teacher_yaw_rad']:7.3f}"
                 f" {t['student_yaw_rad_at_heading_-0.3']:8.3f} {t['student_yaw_rad_at_heading_+0.3']:8.3f}")
        print(f"{i:5d} {t['end']:45s} {t['steps']:5d} {t['stalled_steps']:7d} {t['teacher_full_turn_steps']:13d} "
              f"{left:>5s} {t['teacher_side_changes']:5d}{probe}")
    print(f"# stalled: the student's command under {STALL_FORWARD_MPS} m/s forward, {STALL_VERTICAL_MPS} m/s "
          f"vertical, {STALL_YAW_RAD} rad yaw; teacher turns: of those steps, the teacher's full-rate turns in "
          f"place; flips: changes of their side; at the middle stalled step: heading error (rad), the student's and "
          f"the teacher's yaw change (rad, + left) and the student's with the heading error set to -0.3 and +0.3 "
          f"rad; {time.time() - t0:.0f} s wall")
    first = next((i for i, t in enumerate(trials) if not t["arrived"] and "heading_sweep" in t), None)
    if first is not None:
        sweep = trials[first]["heading_sweep"]
        print(f"# trial {first}, its middle stalled step with the heading error replaced: yaw change (rad, + left)")
        print(f"{'heading':>8s} " + " ".join(f"{h:6.2f}" for h, _, _ in sweep))
        print(f"{'student':>8s} " + " ".join(f"{a:6.3f}" for _, a, _ in sweep))
        print(f"{'teacher':>8s} " + " ".join(f"{b:6.3f}" for _, _, b in sweep))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"policy": args.policy, "teacher": args.teacher, "scenario": args.scenario,
                                         "task": args.task, "seed": args.seed, "trials": trials}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
