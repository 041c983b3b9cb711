"""`huauv demo`: the main job on the built-in defaults.

Until the MAVLink SITL demo lands (issue 7), this flies the behaviour-based navigator in-process
in env1: air-to-water, then water-to-air, through the real sim and geometric controller, with a
live progress line, a summary and a trajectory plot.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="the main job: fly env1 air-to-water and back (plot in out/demo)")
    p.add_argument("--scenario", default="env1")
    p.add_argument("--out", default="out/demo", help="folder for the plot")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)


def run(args) -> int:
    from huauv_stack import evaluation as ev

    results = []
    print(f"huauv demo: BBA navigator in {args.scenario}, MuJoCo sim at 500 Hz, geometric controller at 100 Hz")
    for task in ("air-water", "water-air"):
        t0 = time.perf_counter()
        r = ev.run_trial("bba", args.scenario, task, args.seed, "truth")
        wall = time.perf_counter() - t0
        verdict = "arrived" if r.success else ("collided" if r.collision else "timed out")
        sys.stdout.write(
            f"  {task:<10} {verdict:<9} t_air {r.t_air_s:5.1f} s  t_water {r.t_water_s:5.1f} s  "
            f"({r.steps} steps of 0.2 s in {wall:.2f} s wall, {r.steps * 0.2 / wall:.0f}x real time)\n"
        )
        out = Path(args.out) / f"{args.scenario}_{task}.png"
        ev.plot_trajectories([r], args.scenario, task, out, f"BBA, {args.scenario} {task}: {verdict}")
        results.append(r)
    ok = sum(r.success for r in results)
    print(f"huauv demo: {ok}/2 missions reached the target; plots in {args.out}/")
    return 0 if ok == 2 else 1
