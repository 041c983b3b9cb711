"""`huauv eval`: the paper's evaluation protocol (see huauv_stack/learn/evaluation.py)."""

from __future__ import annotations

import json
import time
from pathlib import Path

from huauv_stack.commands.outputs import finite_json, output_dir, output_file
from huauv_stack.errors import UserError

# evaluation.TABLE_POLICIES, not imported here so that the CLI starts light (tests/test_eval.py)
TABLE_POLICIES = "td3-lstm,sac-lstm,ddpg-mlp,sac-mlp,bba,bba-glide,bba-glide-late,bba-glide-wide,bba-glide-squeeze"
SUITE_DIR = Path("out") / "suites"  # generated suite scenarios as TOML, one folder per suite


def add_parser(sub) -> None:
    p = sub.add_parser("eval", help="evaluate a policy over N trials (the paper's protocol)")
    p.add_argument("--policy", default="bba",
                   help="bba, bba-glide, bba-glide-late (or another BBA variant), bundled:NAME, a policy .npz, a run "
                        "folder (its policy.npz) or an .onnx")
    p.add_argument("--scenario", default=None, help="scenario name or TOML path (default: env1)")
    p.add_argument("--task", default=None, choices=["air-water", "water-air"],
                   help="the scenario's task: its start and target (default: air-water; with --suite: both)")
    p.add_argument("--trials", type=int, default=None, help="trials per row (default: 100, the paper's)")
    p.add_argument("--seed", type=int, default=0, help="row seed: trial i runs reset(seed = 100003 * SEED + i)")
    p.add_argument("--localization", default="truth", choices=["truth", "ekf"],
                   help="what the policy's target values come from: ground truth or the companion's EKF")
    p.add_argument("--workers", type=int, default=1, help="processes running trials in parallel")
    p.add_argument("--json", dest="json_out", metavar="FILE", help="write the row's JSON here")
    p.add_argument("--plot", metavar="PNG", help="trajectory plot (top and side views)")
    p.add_argument("--table", action="store_true", help="run or collect all rows, print Table I")
    p.add_argument("--results-dir", default="out/eval", help="where --table keeps row JSON and plots")
    p.add_argument("--policies", default=None,
                   help="rows of --table (bundled names, bba and its variants; default: "
                        f"{TABLE_POLICIES}); with --suite: policies evaluated beside --policy")
    p.add_argument("--suite", choices=["validation", "test", "train"],
                   help="every scenario of a generated suite (docs/scenarios.md), both tasks unless --task; "
                        "prints the per-scenario breakdown and the total, plots per-scenario success bars "
                        "(train: the 2000 training scenarios; take a slice with --scenarios N)")
    p.add_argument("--trials-per-scenario", type=int, default=1, help="with --suite: trials per scenario and task")
    p.add_argument("--scenarios", type=int, default=None, metavar="N",
                   help="with --suite: only its first N scenarios (a quick look; a suite figure uses all)")
    p.add_argument("--rerun", action="store_true", help="with --table: rerun every row, even one whose cached JSON "
                   "matches (a row whose key differs is always rerun)")
    p.add_argument("--any-commit", action="store_true",
                   help="with --table: reuse a cached row made by another code commit (the policy, scenario, "
                        "trials, seed and localization must still match); the table says which rows")
    p.add_argument("--supervised", action="store_true",
                   help="one row: the learned policy flies under the supervisor, the BBA taking over on a fault, "
                        "as `huauv fly` flies it (docs/supervisor.md); the row adds the policy's share of the steps")
    p.add_argument("--supervisor-param", action="append", default=[], metavar="NAME=VALUE",
                   help="with --supervised: override a supervisor parameter (docs/supervisor.md), repeatable")
    p.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS", help="run trials as Ray tasks")
    p.set_defaults(func=run)


def run(args) -> int:
    from huauv_stack.learn import evaluation as ev

    if args.supervisor_param and not args.supervised:
        raise UserError("--supervisor-param goes with --supervised")
    if args.supervised and (args.suite or args.table):
        raise UserError("--supervised is for one row: leave out --suite and --table")
    if args.suite:
        return _suite(args, ev)
    if args.scenarios is not None or args.trials_per_scenario != 1:
        raise UserError("--scenarios and --trials-per-scenario go with --suite")
    args.scenario = args.scenario or "env1"
    args.task = args.task or "air-water"
    args.trials = 100 if args.trials is None else args.trials
    if args.table:
        if args.json_out or args.plot:
            raise UserError("--json and --plot are for one row; --table writes into --results-dir")
        return _table(args, ev)
    if args.rerun or args.any_commit:
        raise UserError("--rerun and --any-commit go with --table")
    json_out = output_file(args.json_out, "--json", (".json",))  # checked before the trials run
    plot = output_file(args.plot, "--plot", (".png",))
    t0 = time.perf_counter()
    supervisor = tuple(args.supervisor_param) if args.supervised else None
    row, results = ev.run_row(args.policy, args.scenario, args.task, args.trials, args.seed,
                              args.localization, args.workers, ray_address=args.ray, supervisor=supervisor)
    wall = time.perf_counter() - t0
    print(json.dumps(row))
    print(f"# {row['successes']}/{row['trials']} successes, wall {wall:.1f} s with {args.workers} worker(s)")
    if supervisor is not None:
        print(f"# supervised: the learned policy flew {100 * row['policy_share_mean']:.1f} % of the steps (lowest "
              f"trial {100 * row['policy_share_min']:.1f} %), {row['handovers_mean']:.2f} hand-overs per trial; "
              f"{row['arrived_policy_90']}/{row['trials']} arrived with the policy flying >= 90 %")
    if row["misses"]:
        print(f"# misses by end reason: {ev.format_misses(row['misses'])}")
    if json_out:
        json_out.write_text(json.dumps(row, indent=1) + "\n")
    if plot:
        ev.plot_trajectories(results, args.scenario, args.task, plot,
                             f"{args.policy} in {args.scenario}, {args.task}: {row['successes']}/{row['trials']}")
    return 0


def _table(args, ev) -> int:
    """Every row of Table I: a cached row JSON is reused only when its key (ev.KEY_FIELDS: the
    request, the code's commit, the policy's and the scenario's sha256) matches; otherwise the
    row is recomputed and the line says why."""
    if args.trials < 1:
        raise UserError(f"--trials must be >= 1, got {args.trials}")
    names = [p.strip() for p in (args.policies or TABLE_POLICIES).split(",") if p.strip()]
    if not names:
        raise UserError("--policies: give at least one name")
    out = output_dir(str(Path(args.results_dir) / args.localization), "--results-dir")
    rows = []
    for scenario in ("env1", "env2"):
        for task in ("air-water", "water-air"):
            for name in names:
                spec = name if name in ev.BBA_SPECS else f"bundled:{name}"
                if spec not in ev.BBA_SPECS and not (ev.BUNDLED_DIR / name).exists():
                    print(f"# skipping {spec}: not bundled yet")
                    continue
                key = ev.row_key(spec, scenario, task, args.trials, args.seed, args.localization)
                f = out / f"{scenario}_{task}_{name}.json"
                if f.exists() and not args.rerun:
                    try:
                        cached = json.loads(f.read_text())
                    except ValueError:
                        cached = {}
                    diff = ev.key_mismatch(cached, key, args.any_commit)
                    if not diff:
                        note = ""
                        if cached.get("commit") != key["commit"]:
                            note = f" (made by commit {str(cached.get('commit'))[:12]}; --any-commit)"
                        print(f"# {scenario} {task} {name}: cached {f}{note}")
                        rows.append(cached)
                        continue
                    print(f"# {scenario} {task} {name}: recomputing, the cached row's key differs: {'; '.join(diff)}")
                row, results = ev.run_row(spec, scenario, task, args.trials, args.seed, args.localization,
                                          args.workers, ray_address=args.ray)
                f.write_text(json.dumps(row, indent=1) + "\n")
                ev.plot_trajectories(results, scenario, task, out / f"{scenario}_{task}_{name}.png",
                                     f"{spec} in {scenario}, {task}: {row['successes']}/{row['trials']}")
                rows.append(row)
    print(ev.format_table(rows))
    trials = sorted({r["trials"] for r in rows})
    ev.plot_success_bars(rows, out / "success.png",
                         f"Table I, localization {args.localization}: {'/'.join(map(str, trials))} trials per row")
    print(f"# rows and plots in {out}")
    return 0


def _suite_spec(name: str, ev) -> str:
    """A --policies entry: bba, bba-glide, a spec with a colon or a path as given; a bare
    bundled name (as --table takes) as bundled:NAME."""
    if name in ev.BBA_SPECS or ":" in name or Path(name).exists() or not (ev.BUNDLED_DIR / name).is_dir():
        return name
    return f"bundled:{name}"


def _suite(args, ev) -> int:
    """`--suite`: every scenario of the suite (written as TOML under out/suites/SUITE/, loaded
    by path as any scenario) for both tasks or --task, for --policy and the --policies beside
    it; the breakdown, the totals, a plot and the JSON (the --policy's totals at the top level,
    its rows in "rows", the others' in "beside")."""
    if args.table or args.scenario is not None or args.trials is not None:
        raise UserError("--suite runs its own scenarios: leave out --table, --scenario and --trials "
                        "(use --trials-per-scenario)")
    if args.rerun or args.any_commit or args.ray:
        raise UserError("--rerun, --any-commit and --ray are not for --suite")
    if args.scenarios is not None and args.scenarios < 1:
        raise UserError(f"--scenarios must be >= 1, got {args.scenarios}")
    json_out = output_file(args.json_out, "--json", (".json",))
    plot = output_file(args.plot or str(Path("out") / "eval" / f"suite-{args.suite}.png"), "--plot", (".png",))
    tasks = (args.task,) if args.task else ("air-water", "water-air")
    specs = [args.policy]
    for name in (args.policies or "").split(","):
        spec = _suite_spec(name.strip(), ev) if name.strip() else None
        if spec and spec not in specs:
            specs.append(spec)
    files = ev.write_suite_scenarios(args.suite, SUITE_DIR / args.suite, args.scenarios)
    t0 = time.perf_counter()
    results = []
    for spec in specs:
        results.append(ev.run_suite(spec, args.suite, files, tasks, args.trials_per_scenario, args.seed,
                                    args.localization, args.workers))
    wall = time.perf_counter() - t0
    print(ev.format_suite(results))
    for r in results:
        print(f"# {r['policy']} on suite {args.suite}: {r['successes']}/{r['trials']} successes "
              f"({r['success_pct']:.1f} %), {r['collisions']} collisions, {r['timeouts']} timeouts, "
              f"localization {r['localization']}")
        if r["misses"]:
            print(f"#   misses by end reason: {ev.format_misses(r['misses'])}")
    print(f"# scenarios in {SUITE_DIR / args.suite}; wall {wall:.1f} s with {args.workers} worker(s)")
    out = {**results[0], "beside": results[1:]}
    if json_out:
        json_out.write_text(json.dumps(finite_json(out), indent=1) + "\n")
        print(f"# JSON in {json_out}")
    title = (f"suite {args.suite} ({results[0]['scenarios']} scenarios, {args.trials_per_scenario} trial(s) each, "
             f"localization {args.localization}): " + ", ".join(
                 f"{ev._policy_label(r['policy'])} {r['successes']}/{r['trials']}" for r in results))
    ev.plot_suite(results, plot, title)
    print(f"# plot in {plot}")
    return 0
