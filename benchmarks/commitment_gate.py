"""Does a student's commitment at ties on validation predict its env2 hover? (issue 16)

The recipe probes of sessions 26-27 gated on `benchmarks/tie_commitment.py`'s mean commitment
over the validation suite's ties, a stand-in for the hover in front of env2's half wall that the
validation score does not see (docs/agents.md, "Ties of sides"). This joins every policy that
has both measures, the commitment from tie_commitment.py's output and its env2 arrivals from
stall_count.py's (or a `huauv eval --json` row's), and prints them side by side with Spearman's
rank correlation: a gate is worth keeping only if the students it would stop are the ones that
hover.

    .venv/bin/python benchmarks/commitment_gate.py \
        --commitment benchmarks/swift_probe/tie_commitment_ahead_validation_seed1.txt [...] \
        --env2 benchmarks/commitment_gate/stall_env2_water-air.txt [...] [--hover-below 27]

Both accept the scripts' text tables (a header line starting "policy", then one row a policy:
its path first, then the numbers) or their --json files. A policy met in two files of one kind
keeps the last one's value. Reported only; env2 decides nothing here but whether the gate
measures what it was meant to.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from scipy.stats import spearmanr


def _table_rows(path: Path) -> list[list[str]]:
    """The rows of a text table under its 'policy' header, split on whitespace."""
    rows, seen_header = [], False
    for line in path.read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        if line.startswith("policy"):
            seen_header = True
            continue
        if seen_header:
            rows.append(line.split())
    if not seen_header:
        raise SystemExit(f"{path}: no table header line starting with 'policy'")
    return rows


def read_commitment(path: Path) -> dict[str, float]:
    """policy -> mean commitment, from tie_commitment.py's table or --json."""
    if path.suffix == ".json":
        return {p: float(v["mean"]) for p, v in json.loads(path.read_text())["policies"].items()}
    return {r[0]: float(r[1]) for r in _table_rows(path)}


def read_arrivals(path: Path) -> dict[str, tuple[int, int]]:
    """policy -> (arrived, trials), from stall_count.py's table or --json, or one eval row's JSON."""
    if path.suffix == ".json":
        d = json.loads(path.read_text())
        if "policies" in d:
            return {p: (int(v["arrived"]), int(v["trials"])) for p, v in d["policies"].items()}
        if {"policy", "trials", "successes"} <= d.keys():
            return {d["policy"]: (int(d["successes"]), int(d["trials"]))}
        raise SystemExit(f"{path}: neither stall_count.py's --json nor a huauv eval row")
    return {r[0]: (int(r[2]), int(r[1])) for r in _table_rows(path)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--commitment", nargs="+", type=Path, required=True, help="tie_commitment.py outputs (validation)")
    ap.add_argument("--env2", nargs="+", type=Path, required=True, help="stall_count.py outputs or eval rows (env2)")
    ap.add_argument("--hover-below", type=int, default=27,
                    help="a student hovers when it arrives in fewer trials than this (default 27 of 30: 90 %%)")
    a = ap.parse_args(argv)
    for p in [*a.commitment, *a.env2]:
        if not p.is_file():
            ap.error(f"{p}: no such file")
    commitment: dict[str, float] = {}
    for p in a.commitment:
        commitment.update(read_commitment(p))
    arrivals: dict[str, tuple[int, int]] = {}
    for p in a.env2:
        arrivals.update(read_arrivals(p))
    both = sorted((commitment[p], arrivals[p], p) for p in commitment.keys() & arrivals.keys())
    if len(both) < 3:
        ap.error(f"only {len(both)} policies have both measures; need at least 3")
    width = max(len(p) for *_, p in both)
    print(f"# {len(both)} policies with both a validation commitment and an env2 count; "
          f"'hovers': under {a.hover_below} arrivals")
    print(f"{'policy':<{width}}  commitment  arrived  hovers")
    for c, (arr, n), p in both:
        print(f"{p:<{width}}  {c:10.3f}  {arr:3d}/{n:<3d}  {'yes' if arr < a.hover_below else ''}")
    rho, pval = spearmanr([c for c, *_ in both], [arr / n for _, (arr, n), _ in both])
    hovering = [c for c, (arr, _), _ in both if arr < a.hover_below]
    print(f"Spearman's rho (commitment, arrival share) = {rho:.3f}, p = {pval:.3f}")
    if hovering:
        above = sum(c > max(hovering) for c, *_ in both)
        below = [c for c, (arr, _), _ in both if c <= max(hovering) and arr >= a.hover_below]
        print(f"{len(hovering)} hover, commitments {', '.join(f'{c:.3f}' for c in hovering)}; "
              f"a gate at their highest ({max(hovering):.3f}) would pass {above} policies and also stop "
              f"{len(below)} that do not hover")
    else:
        print("no policy hovers")
    return 0


if __name__ == "__main__":
    sys.exit(main())
