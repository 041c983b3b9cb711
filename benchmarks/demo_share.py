"""The demo's target, measured over runs: `huauv demo` (SITL and navigator as two processes,
env2 air-to-water and back) run once per SITL seed, and per run the learned policy's share of
each leg's steps. The target (issue 16) is both legs arriving with the policy flying >= 90 % of
each leg's steps. One run is not a measurement: the SITL's wind and noise follow its seed, and
even one seed's runs differ by a few steps (the navigator and the SITL are two processes).

    .venv/bin/python benchmarks/demo_share.py [--seeds 0-9] [--policy bundled:sac-lstm]
        [--supervisor-param NAME=VALUE ...] [--speedup max] [--json FILE]

Prints one line per run and the medians; `--json` keeps every run's demo.json.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def seed_list(text: str) -> list[int]:
    """'0-9' or '0,3,5' (ValueError naming the text otherwise)."""
    try:
        if "-" in text:
            lo, hi = (int(x) for x in text.split("-", 1))
            if hi < lo:
                raise ValueError
            return list(range(lo, hi + 1))
        return [int(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(f"--seeds {text!r}: give A-B or A,B,C (integers)") from None


def leg_shares(demo: dict) -> list[float]:
    """The learned policy's share of each leg's steps (0 for a leg without steps)."""
    return [leg["steps_by_mode"].get("policy", 0) / leg["steps"] if leg["steps"] else 0.0 for leg in demo["per_leg"]]


def both_arrived(demo: dict) -> bool:
    legs = demo["per_leg"]
    return len(legs) == 2 and all(leg["outcome"] == "arrived" for leg in legs)


def meets_target(demo: dict, share: float = 0.9) -> bool:
    """Both legs arrived, the policy flying >= share of each leg's steps."""
    return both_arrived(demo) and min(leg_shares(demo)) >= share


def run_demo(seed: int, policy: str, speedup: str, params: list[str], out: Path) -> dict:
    cmd = [sys.executable, "-m", "huauv_stack.cli", "demo", "--out", str(out), "--speedup", speedup, "--seed",
           str(seed), "--policy", policy]
    for item in params:
        cmd += ["--supervisor-param", item]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        raise RuntimeError(f"huauv demo --seed {seed} exited {r.returncode}:\n{(r.stdout + r.stderr)[-2000:]}")
    return json.loads((out / "demo.json").read_text())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0-9", help="SITL seeds, A-B or A,B,C (default 0-9)")
    ap.add_argument("--policy", default="bundled:sac-lstm")
    ap.add_argument("--speedup", default="max")
    ap.add_argument("--supervisor-param", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--json", type=Path, default=None, help="write every run's demo.json here, as a list")
    a = ap.parse_args(argv)
    try:
        seeds = seed_list(a.seeds)
    except ValueError as err:
        ap.error(str(err))
    runs, t0 = [], time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            demo = run_demo(seed, a.policy, a.speedup, a.supervisor_param, Path(tmp) / str(seed))
            runs.append(demo)
            legs = ", ".join(f"{leg['task']} {leg['outcome']} {100 * s:.0f} %"
                             for leg, s in zip(demo["per_leg"], leg_shares(demo), strict=True))
            print(f"seed {seed}: {legs}; both >= 90 %: {'yes' if meets_target(demo) else 'no'}", flush=True)
    per_leg = list(zip(*(leg_shares(d) for d in runs), strict=True))
    medians = ", ".join(f"{runs[0]['per_leg'][k]['task']} {100 * statistics.median(v):.0f} %"
                        for k, v in enumerate(per_leg))
    print(f"{a.policy}, supervisor overrides {a.supervisor_param or 'none'}: median share per leg {medians}; "
          f"runs meeting the target {sum(map(meets_target, runs))}/{len(runs)}; "
          f"both legs arrived {sum(map(both_arrived, runs))}/{len(runs)}; wall {time.perf_counter() - t0:.0f} s")
    if a.json:
        a.json.write_text(json.dumps(runs, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
