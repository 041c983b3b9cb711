"""`huauv plot-training RUN... [--out PNG]`: learning curves from each run's progress.csv
(huauv_stack/learn/training_curves.py). RUN: bundled:NAME, a training run folder or a
progress.csv."""

from __future__ import annotations

from huauv_stack.commands.outputs import output_file


def add_parser(sub) -> None:
    p = sub.add_parser("plot-training", help="learning curves (success rate, reward, wall time) from progress.csv",
                       description=__doc__)
    p.add_argument("runs", nargs="+", metavar="RUN", help="bundled:NAME, a run folder or a progress.csv")
    p.add_argument("--out", default="out/training.png", help="the PNG to write")
    p.add_argument("--title", default="", help="figure title (default: 'learning curves (progress.csv)')")
    p.set_defaults(func=run)


def run(args) -> int:
    from huauv_stack.learn.training_curves import plot_curves, read_curve

    out = output_file(args.out, "--out", (".png",))
    curves = [read_curve(r) for r in args.runs]  # every RUN checked before drawing
    plot_curves(curves, out, args.title)
    for c in curves:
        last = c.at(int(c.episode[-1]))
        line = (f"{c.name}: {last['episode']} episodes, {last['global_step']} env steps, training success "
                f"{last['success_rate']:.0%} over the last 100, loop wall {last['wall_s']:.0f} s")
        if c.chosen_episode is not None:
            ch = c.at(c.chosen_episode)
            line += f"; shipped snapshot episode {ch['episode']}: training success {ch['success_rate']:.0%}"
        print(line)
    print(f"wrote {out}")
    return 0
