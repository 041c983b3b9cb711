"""Who flies under the supervisor: for each policy, scenario and task, `huauv eval --supervised`
with the supervisor's collision rule as it is, as it was, and as it could be, side by side:
distance alone (0.8 m in, 1.1 m clear: `collision_floor_m=0.8 collision_ttc_s=0`), the time to
collision at the smoothed one-step closing speed (the default to session 12:
`imminent_window_s=0`), that with the hand-back judged over a 2 s window down to 0.6 m
(`handback_window_s=2 handback_range_m=0.6`; never the default, docs/supervisor.md), and the
time to collision at the closing speed fitted over 2 s (the default since session 13); and, on
top of that, the progress check (`progress_window_s` 10 or 20 s: columns 5 and 6, flown only when
--rules names them). Every rule is written as overrides of today's defaults.
Prints a markdown table of successes, collisions and the learned policy's share of the steps;
every cell is a row the command computed (docs/supervisor.md quotes its output).

    .venv/bin/python benchmarks/supervisor_share.py [--trials 20] [--workers 1]
        [--policies sac-lstm,td3-lstm] [--scenarios env1,env2] [--rules 1,2,3,4] [--rules 4,5,6] [--localization ekf]
        [--json FILE]
    .venv/bin/python benchmarks/supervisor_share.py --suite validation [--trials 1]   # 40 scenes pooled
    .venv/bin/python benchmarks/supervisor_share.py --print FILE   # the table of a saved --json

A cell: arrivals, collisions, the policy's mean share of the steps (the lowest trial's), and the
trials that arrived with the policy flying >= 90 % of the steps (the demo's target).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

RULES = {
    "distance alone (before)": ("collision_floor_m=0.8", "collision_ttc_s=0", "imminent_window_s=0"),
    "time to collision, one-step speed (before)": ("imminent_window_s=0",),
    "and the hand-back over a 2 s window at 0.6 m": ("imminent_window_s=0", "handback_window_s=2",
                                                      "handback_range_m=0.6"),
    "time to collision, speed fitted over 2 s (the default)": (),
    # the progress check (docs/supervisor.md, "Progress"), on top of the default collision rule
    "and no progress for 10 s hands over": ("progress_window_s=10",),
    "and no progress for 20 s hands over": ("progress_window_s=20",),
}
# the names session 12's rows (benchmarks/supervisor/share_*.json) carry, when the one-step speed
# was the default and the fit an option: --print puts them in today's columns
OLD_NAMES = {
    "time to collision (the default)": "time to collision, one-step speed (before)",
    "the default with the hand-over's closing speed over 2 s": "time to collision, speed fitted over 2 s (the default)",
}


def policy_spec(name: str) -> str:
    """A bundled name as `bundled:NAME`; a spec (a path, or with its own prefix) as it is."""
    return name if ("/" in name or ":" in name or name.endswith(".npz")) else f"bundled:{name}"


def cell(row: dict) -> str:
    return (f"{row['successes']}/{row['trials']}, {row['collisions']}, {100 * row['policy_share_mean']:.0f} % "
            f"({100 * row['policy_share_min']:.0f} %), {row['arrived_policy_90']}")


def pooled(rows: list[dict], scenario: str) -> dict:
    """Rows of one (policy, task, rule) over several scenarios as one: the counts summed, the
    share's mean weighted by trials, its minimum the lowest."""
    n = sum(r["trials"] for r in rows)
    return {**rows[0], "scenario": scenario, "trials": n,
            **{k: sum(r[k] for r in rows) for k in ("successes", "collisions", "timeouts", "arrived_policy_90")},
            "policy_share_mean": sum(r["policy_share_mean"] * r["trials"] for r in rows) / n,
            "policy_share_min": min(r["policy_share_min"] for r in rows),
            "misses": {k: sum((r.get("misses") or {}).get(k, 0) for r in rows)
                       for k in {k for r in rows for k in (r.get("misses") or {})}},
            "scenarios": [r["scenario"] for r in rows]}


def table(rows: list[dict]) -> list[str]:
    """One line per (policy, scenario, task), one cell per rule, in the order the rows came."""
    head = "| policy | scenario | task | " + " | ".join(RULES) + " |"
    lines = [head, "| --- " * (3 + len(RULES)) + "|"]
    by_line: dict[tuple, dict] = {}
    for r in rows:
        rule = OLD_NAMES.get(r["rule"], r["rule"])
        by_line.setdefault((r["policy"].removeprefix("bundled:"), r["scenario"], r["task"]), {})[rule] = r
    for (name, scenario, task), cells in by_line.items():
        lines.append(f"| {name} | {scenario} | {task} | "
                     + " | ".join(cell(cells[rule]) if rule in cells else "-" for rule in RULES) + " |")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--policies", default="sac-lstm,td3-lstm",
                   help="comma-separated bundled names or policy specs (a run's policies/episode_N.npz)")
    p.add_argument("--scenarios", default="env1,env2")
    p.add_argument("--suite", choices=["validation"], default=None,
                   help="instead of --scenarios: every scenario of the suite, --trials each, pooled per task")
    p.add_argument("--rules", default="1,2,3,4",
                   help=f"the columns to fly, numbered 1-{len(RULES)} in the order of the table "
                        "(default 1,2,3,4: the collision rules)")
    p.add_argument("--localization", default="ekf", choices=["truth", "ekf"])
    p.add_argument("--json", metavar="FILE", help="write every row here")
    p.add_argument("--print", dest="print_json", metavar="FILE", help="print the table of a saved --json and stop")
    a = p.parse_args(argv)
    if a.print_json:
        rows = json.loads(Path(a.print_json).read_text())
        print("\n".join(table(rows)))
        print(f"# {rows[0]['trials']} trials per cell, localization {rows[0]['localization']}, evaluation seed "
              f"{rows[0]['seed']}, commit {str(rows[0]['commit'])[:12]}")
        return 0
    columns = [k.strip() for k in a.rules.split(",")]
    if not all(k.isdigit() and 1 <= int(k) <= len(RULES) for k in columns):
        p.error(f"--rules {a.rules!r}: give column numbers 1-{len(RULES)}, comma-separated")
    chosen = [list(RULES)[int(k) - 1] for k in columns]
    from huauv_stack.learn.evaluation import run_row, write_suite_scenarios

    groups = ({a.suite: [str(f) for f in write_suite_scenarios(a.suite, ROOT / "out" / "suites" / a.suite)]}
              if a.suite else {s: [s] for s in a.scenarios.split(",")})
    rows = []
    t0 = time.perf_counter()
    for name in a.policies.split(","):
        for group, scenarios in groups.items():
            for task in ("air-water", "water-air"):
                for rule in chosen:
                    overrides = RULES[rule]
                    cells = [run_row(policy_spec(name), sc, task, a.trials, 0, a.localization, a.workers,
                                     progress=False, supervisor=overrides)[0] for sc in scenarios]
                    rows.append({**(pooled(cells, group) if a.suite else cells[0]), "rule": rule})
                print(table(rows)[-1], flush=True)
    print("\n".join(table(rows)))
    print(f"# {a.trials} trials per cell, localization {a.localization}, evaluation seed 0; "
          f"wall {time.perf_counter() - t0:.0f} s")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
