"""Where the contacts "outside the ring's plane" happen: the structure each one met, the face, and
the height the vehicle flew at against the start-to-target line's.

    .venv/bin/python benchmarks/unseen_contacts.py --policy bba-glide-wide --trials-per-scenario 3 --workers 2

Flies POLICY on a generated suite (EKF in the loop, as the selection does) and, for every trial
that ended on a contact with more than 1 m free on every beam the step before
(huauv_stack/learn/evaluation.py, `end_reason`), takes the obstacle nearest the hull's centre at
the contact and says which face it met: a box's or column's top ("from above") or bottom ("from
below"), a horizontal pipe from above or below, or a side. The LIDAR ring is 0.075 m above the
hull's centre (sim/models/huauv.xml), so a top between the ring and the hull's bottom is in no
range. `line z` is the altitude of the straight start-to-target line at the contact's horizontal
place: the generator centres the structures it puts across a task's line on that line's altitude
(sim/generator.py, `_feature`), so `seen from the line` counts the contacts whose structure a
ring flown along the line would have had in its plane.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from huauv_stack.learn.evaluation import TRIAL_SEED_STRIDE, run_trial, trial_map, write_suite_scenarios  # noqa: E402
from sim.generator import aabb  # noqa: E402
from sim.scenario import Box, Pipe, Scenario, load_scenario  # noqa: E402

RING_ABOVE_CENTRE_M = 0.075  # sim/models/huauv.xml: the LIDAR site over the hull's centre


def vertical_extent_m(ob) -> tuple[float, float]:
    """(bottom, top) of an obstacle in world z (m)."""
    lo, hi = aabb(ob)
    return float(lo[2]), float(hi[2])


def face_met(ob, p: np.ndarray) -> tuple[str, float]:
    """(which face of `ob` the point p is nearest, p's height over that face in m; 0 for a side)."""
    bottom, top = vertical_extent_m(ob)
    if isinstance(ob, Pipe):
        axis_z = (ob.start[2] + ob.end[2]) / 2
        return ("pipe from above", p[2] - top) if p[2] >= axis_z else ("pipe from below", p[2] - bottom)
    kind = "box" if isinstance(ob, Box) else "column"
    if p[2] > top:
        return f"{kind} top", p[2] - top
    if p[2] < bottom:
        return f"{kind} bottom", p[2] - bottom
    return f"{kind} side", 0.0


def line_z_m(scn: Scenario, task: str, p: np.ndarray) -> float:
    """The straight start-to-target line's altitude at p's horizontal place (projected on it)."""
    a, b = np.asarray(scn.tasks[task].start), np.asarray(scn.tasks[task].target)
    ab = b[:2] - a[:2]
    t = float(np.clip((p[:2] - a[:2]) @ ab / float(ab @ ab), 0.0, 1.0))
    return float(a[2] + t * (b[2] - a[2]))


def describe(scn: Scenario, task: str, trajectory_m: np.ndarray) -> dict:
    """The contact at the trajectory's last point: the nearest obstacle, its face, the heights."""
    p = np.asarray(trajectory_m[-1], float)
    ob = min(scn.obstacles, key=lambda o: o.signed_distance(p))
    face, over_face = face_met(ob, p)
    bottom, top = vertical_extent_m(ob)
    lz = line_z_m(scn, task, p)
    ring_z = lz + RING_ABOVE_CENTRE_M  # a ring flown with the hull's centre on the line
    climb = float(trajectory_m[-1][2] - trajectory_m[max(0, len(trajectory_m) - 6)][2])
    return {"face": face, "over_face_m": round(over_face, 3), "z_m": round(float(p[2]), 3),
            "line_z_m": round(lz, 3), "start_z_m": round(scn.tasks[task].start[2], 3),
            "target_z_m": round(scn.tasks[task].target[2], 3), "climb_last_5_steps_m": round(climb, 3),
            "seen_from_line": in_ring_plane(ob, ring_z)}


def in_ring_plane(ob, ring_z_m: float) -> bool:
    """Whether a horizontal ring at ring_z_m cuts the obstacle (so that its beams can return from it)."""
    if isinstance(ob, Pipe):
        return abs(ring_z_m - (ob.start[2] + ob.end[2]) / 2) < ob.radius
    bottom, top = vertical_extent_m(ob)
    return bottom < ring_z_m < top


def _job(args):
    policy, path, task, trial_seed = args
    r = run_trial(policy, path, task, trial_seed, localization="ekf")
    return r.end, r.trajectory_m


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", default="bba-glide-wide",
                    help="a policy spec, as huauv eval takes, or a BBA variant with fields changed, "
                         "BASE@FIELD=VALUE[;FIELD=VALUE] (default bba-glide-wide)")
    ap.add_argument("--suite", default="validation", choices=("validation", "train"),
                    help="the generated suite (default validation; never test, which decides nothing)")
    ap.add_argument("--trials-per-scenario", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0, help="evaluation seed (default 0)")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    if args.trials_per_scenario < 1 or args.workers < 1:
        ap.error("--trials-per-scenario and --workers must be >= 1")
    if "@" in args.policy:  # registered for this process and its forked workers, as the sweeps do
        from huauv_stack.companion.bba import BBA_VARIANTS, variant_params

        try:
            BBA_VARIANTS[args.policy] = variant_params(args.policy)
        except ValueError as err:
            ap.error(f"--policy: {err}")
    files = write_suite_scenarios(args.suite, Path(tempfile.mkdtemp(prefix="huauv-unseen-")))
    jobs = [(args.policy, str(f), task, args.seed * TRIAL_SEED_STRIDE + i)
            for f in files for task in ("air-water", "water-air") for i in range(args.trials_per_scenario)]
    with trial_map(args.workers) as tmap:
        flown = list(tmap(_job, jobs))
    contacts = []
    for (_, path, task, trial_seed), (end, traj) in zip(jobs, flown, strict=True):
        if "outside the ring's plane" in end:
            scn = load_scenario(path)
            contacts.append({"scenario": Path(path).stem, "task": task, "trial_seed": trial_seed, "end": end,
                             **describe(scn, task, traj)})
    print(f"# {args.policy} on {args.suite}: {len(contacts)} contacts outside the ring's plane in {len(jobs)} trials "
          f"(EKF, evaluation seed {args.seed})")
    header = (f"{'scenario':11s} {'task':9s} {'sensor':6s} {'face met':17s} {'over face':>9s} {'z':>6s} "
              f"{'line z':>6s} {'start z':>7s} {'target z':>8s} {'climb 5':>7s} seen from line")
    print(header)
    print("-" * len(header))
    for c in contacts:
        sensor = "lidar" if "(lidar)" in c["end"] else "sonar"
        print(f"{c['scenario']:11s} {c['task']:9s} {sensor:6s} {c['face']:17s} {c['over_face_m']:9.3f} {c['z_m']:6.2f} "
              f"{c['line_z_m']:6.2f} {c['start_z_m']:7.2f} {c['target_z_m']:8.2f} {c['climb_last_5_steps_m']:7.2f} "
              f"{'yes' if c['seen_from_line'] else 'no'}")
    if contacts:
        print("\nby face met: " + "; ".join(f"{n} {f}" for f, n in Counter(c["face"] for c in contacts).most_common()))
        level = sum(abs(c["climb_last_5_steps_m"]) < 0.05 for c in contacts)
        at_endpoint = sum(min(abs(c["z_m"] - c["start_z_m"]), abs(c["z_m"] - c["target_z_m"])) < 0.1 for c in contacts)
        seen = sum(c["seen_from_line"] for c in contacts)
        off_line = [abs(c["z_m"] - c["line_z_m"]) for c in contacts]
        print(f"flying level (under 5 cm in the last 5 steps): {level}; within 0.1 m of the start's or "
              f"the target's altitude: {at_endpoint}")
        print(f"the structure in the ring's plane for a vehicle on the straight line: {seen} of {len(contacts)}; "
              f"height off the line at the contact, median {float(np.median(off_line)):.2f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
