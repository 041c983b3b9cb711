"""`huauv eval`: the paper's evaluation protocol (see huauv_stack/learn/evaluation.py)."""

from __future__ import annotations

import json
import time
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("eval", help="evaluate a policy over N trials (the paper's protocol)")
    p.add_argument("--policy", default="bba", help="bba, bba-glide, bundled:NAME or a path (run dir, .pt or .onnx)")
    p.add_argument("--scenario", default="env1", help="scenario name or TOML path")
    p.add_argument("--task", default="air-water", choices=["air-water", "water-air"])
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--localization", default="truth", choices=["truth", "ekf"])
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--json", dest="json_out", metavar="FILE", help="write the row's JSON here")
    p.add_argument("--plot", metavar="PNG", help="trajectory plot (top and side views)")
    p.add_argument("--table", action="store_true", help="run or collect all rows, print Table I")
    p.add_argument("--results-dir", default="out/eval", help="where --table keeps row JSON and plots")
    p.add_argument("--policies", default="td3-lstm,sac-lstm,ddpg-mlp,sac-mlp,bba,bba-glide",
                   help="rows of --table (bundled names, bba and bba-glide)")
    p.add_argument("--rerun", action="store_true", help="with --table: rerun rows that already have JSON")
    p.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS", help="run trials as Ray tasks")
    p.set_defaults(func=run)


def run(args) -> int:
    from huauv_stack.learn import evaluation as ev

    if args.table:
        return _table(args, ev)
    t0 = time.perf_counter()
    row, results = ev.run_row(args.policy, args.scenario, args.task, args.trials, args.seed,
                              args.localization, args.workers, ray_address=args.ray)
    wall = time.perf_counter() - t0
    print(json.dumps(row))
    print(f"# {row['successes']}/{row['trials']} successes, wall {wall:.1f} s with {args.workers} worker(s)")
    if args.json_out:
        Path(args.json_out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json_out).write_text(json.dumps(row, indent=1) + "\n")
    if args.plot:
        ev.plot_trajectories(results, args.scenario, args.task, Path(args.plot),
                             f"{args.policy} in {args.scenario}, {args.task}: {row['successes']}/{row['trials']}")
    return 0


def _table(args, ev) -> int:
    out = Path(args.results_dir) / args.localization
    rows = []
    for scenario in ("env1", "env2"):
        for task in ("air-water", "water-air"):
            for name in [p.strip() for p in args.policies.split(",") if p.strip()]:
                spec = name if name in ev.BBA_SPECS else f"bundled:{name}"
                if spec not in ev.BBA_SPECS and not (ev.BUNDLED_DIR / name).exists():
                    print(f"# skipping {spec}: not bundled yet")
                    continue
                f = out / f"{scenario}_{task}_{name}.json"
                if f.exists() and not args.rerun:
                    rows.append(json.loads(f.read_text()))
                    continue
                row, results = ev.run_row(spec, scenario, task, args.trials, args.seed, args.localization,
                                          args.workers, ray_address=args.ray)
                f.parent.mkdir(parents=True, exist_ok=True)
                f.write_text(json.dumps(row, indent=1) + "\n")
                ev.plot_trajectories(results, scenario, task, out / f"{scenario}_{task}_{name}.png",
                                     f"{spec} in {scenario}, {task}: {row['successes']}/{row['trials']}")
                rows.append(row)
    print(ev.format_table(rows))
    ev.plot_success_bars(rows, out / "success.png")
    print(f"# rows and plots in {out}")
    return 0
