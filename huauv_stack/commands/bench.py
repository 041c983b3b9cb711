"""`huauv bench NAME [--json]`: performance figures, one JSON object per benchmark.

Each benchmark is huauv_stack/benches/NAME.py with run(quick: bool) -> dict. Figures are
medians over repeats, measured in this process on one core.
"""

from __future__ import annotations

import json

NAMES = ("sim", "controller", "ekf", "policy", "train", "sitl")
MEASURES = {  # what each target measures (each module's docstring has the details)
    "sim": "simulator throughput: 500 Hz physics with medium forces, 100 Hz geometric controller, 5 Hz ranges, "
           "over a 20 s air-water-air mission; the C kernel against the numpy reference",
    "controller": "microseconds per geometric-controller update: generated C against the CasADi VM, "
                  "and the share of one core at 1 kHz",
    "ekf": "EKF cost per IMU prediction and per aiding update, and its share of one core at 200 Hz",
    "policy": "one LSTM policy step (act on an 8-observation window) in torch, onnxruntime and numpy",
    "train": "training throughput per algorithm: env steps/s, gradient steps/s and the projected "
             "1500-episode time, on one thread",
    "sitl": "SITL over MAVLink loopback (two processes): lockstep speed-up of a whole BBA mission and the "
            "setpoint-to-actuation latency in real time",
}


def add_parser(sub) -> None:
    import argparse

    epilog = "targets:\n" + "\n".join(f"  {n:<11} {MEASURES[n]}" for n in NAMES)
    p = sub.add_parser("bench", help="performance benchmarks (one JSON object each)", description=__doc__,
                       epilog=epilog, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("name", choices=NAMES, help="what to measure (see targets below)")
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
