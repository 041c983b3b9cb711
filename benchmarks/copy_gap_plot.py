"""Teacher against students: each teacher's validation score beside its LSTM students', all at
evaluation seed 1 (three trials a scenario and task, of 240; the students' env1 trials left
out), from the JSON the probes wrote. It draws docs/agents.md's "A teacher that knows the map"
figure and prints the numbers it draws.

    .venv/bin/python benchmarks/copy_gap_plot.py [--out benchmarks/map_level_probe/copy_gap.png]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
B = ROOT / "benchmarks"

# (label, teacher JSON and how to read it, the students' selection JSONs at evaluation seed 1)
ROWS = [
    ("bba-glide-squeeze\n(bundled)", ("beside", B / "climb_probe/teachers_validation_seed1.json"),
     [B / "squeeze_rotate_probe/selection_td3-lstm_seed1.json",
      B / "squeeze_rotate_probe/selection_sac-lstm_seed1.json"]),
    ("bba-glide-climb", ("suite", B / "climb_probe/teachers_validation_seed1.json"),
     [B / "climb_probe/selection_td3-lstm_seed1.json", B / "climb_probe/selection_sac-lstm_seed1.json"]),
    ("map", ("map", B / "map_level_probe/teacher_map_validation_seed1.json"),
     [B / "map_probe/selection_td3-lstm_seed1_seed0only.json",
      B / "map_probe/selection_sac-lstm_seed1_seed0only.json"]),
    ("map-level", ("map", B / "map_level_probe/teacher_map-level_validation_seed1.json"),
     [B / "map_level_probe/selection_td3-lstm_seed1_seed0only.json",
      B / "map_level_probe/selection_sac-lstm_seed1_seed0only.json"]),
]


def teacher_score(kind: str, path: Path) -> int:
    j = json.loads(path.read_text())
    if kind == "beside":
        return int(j["beside"][0]["successes"])
    return int(j["successes"])


def student_scores(paths: list[Path]) -> list[tuple[str, int]]:
    out = []
    for p in paths:
        for r in json.loads(p.read_text())["results"]:
            algo = "td3-lstm" if "td3-lstm" in r["policy"] else "sac-lstm"
            out.append((algo, int(r["air-water"]) + int(r["water-air"])))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=B / "map_level_probe" / "copy_gap.png")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i, (label, (kind, tpath), spaths) in enumerate(ROWS):
        t = teacher_score(kind, tpath)
        st = student_scores(spaths)
        ax.bar(i, t, width=0.6, color="#cccccc", edgecolor="k", label="teacher" if i == 0 else None)
        for algo, marker, dx in (("td3-lstm", "o", -0.12), ("sac-lstm", "s", 0.12)):
            ys = [s for a, s in st if a == algo]
            ax.scatter([i + dx] * len(ys), ys, marker=marker, color="C0" if algo == "td3-lstm" else "C1", zorder=3,
                       label=f"{algo} students" if i == 0 else None)
        print(f"{label.splitlines()[0]}: teacher {t}/240, students " + ", ".join(f"{a} {s}" for a, s in st))
    ax.set_xticks(range(len(ROWS)), [r[0] for r in ROWS])
    ax.set_ylim(150, 262)
    ax.set_ylabel("validation successes of 240 (evaluation seed 1)")
    ax.set_title("A student keeps what its teacher's choices depend on in the observation")
    ax.legend(loc="upper left", ncol=3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
