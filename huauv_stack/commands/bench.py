"""`huauv bench NAME [--json]`: performance figures, one JSON object per benchmark.

Each benchmark is huauv_stack/benches/NAME.py with run(quick: bool) -> dict. Figures are
medians over repeats, measured in this process on one core.
"""

from __future__ import annotations

import json

NAMES = ("sim", "controller", "ekf", "policy", "train", "sitl")


def add_parser(sub) -> None:
    p = sub.add_parser("bench", help="performance benchmarks (one JSON object each)")
    p.add_argument("name", choices=NAMES)
    p.add_argument("--json", action="store_true", help="print only the JSON object")
    p.add_argument("--quick", action="store_true", help="fewer repeats (for smoke tests)")
    p.set_defaults(func=run)


def run(args) -> int:
    from huauv_stack.benches import controller, ekf, policy, sim, sitl, train

    mod = {"sim": sim, "controller": controller, "ekf": ekf, "policy": policy, "train": train, "sitl": sitl}[args.name]
    result = mod.run(quick=args.quick)
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k:>28}: {v}")
    return 0
