"""`huauv demo`: the main job. `huauv sitl` and `huauv fly` as two processes over loopback UDP
MAVLink: the navigator flies env2 air-to-water, then water-to-air from where it ended, with a
live progress line; at the end a summary and trajectory plots (out/demo/).

Who flew: the navigator runs the policy under the supervisor, which hands the vehicle to the BBA
on a fault (docs/supervisor.md). Each leg's summary line and demo.json say how many steps the
learned policy flew and how many the BBA, and why it took over; each plot colours the path by
who flew it and marks the hand-overs.

The policy is the bundled SAC-LSTM when it is bundled, else the behaviour-based navigator (BBA).
A demo that ran exits 0 whatever the legs' outcomes (its lines and demo.json say them);
--require-arrival makes a missed target exit 1, for scripts. Broken machinery (the SITL exits,
the navigator writes no summary) is an error, exit 2.
The SITL runs --speedup 10 in lockstep by default (the flight is the same at any speed; --speedup
1 shows it in real time).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from huauv_stack.commands.outputs import finite_json, fmt_xyz, output_dir
from huauv_stack.errors import UserError


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="the main job: SITL + navigator over MAVLink, env2 air-to-water and back")
    p.add_argument("--scenario", default="env2", help="scenario name or TOML path (needs both tasks)")
    p.add_argument("--policy", default=None, help="any policy spec of huauv fly (default: bundled:sac-lstm if "
                   "bundled, else bba)")
    p.add_argument("--speedup", default="10", help="SITL speed (1 = real time, 'max'); lockstep when not 1")
    p.add_argument("--out", default="out/demo", help="folder for the plots, tlogs and summaries")
    p.add_argument("--seed", type=int, default=0, help="the SITL's seed (wind and sensor noise)")
    p.add_argument("--supervisor-param", action="append", default=[], metavar="NAME=VALUE",
                   help="override a supervisor parameter for both legs (docs/supervisor.md), repeatable, as "
                        "huauv fly takes it")
    p.add_argument("--require-arrival", action="store_true",
                   help="exit 1 unless both legs reach their targets (by default a demo that ran exits 0 and "
                        "its summary says how each leg ended)")
    p.set_defaults(func=run)


def _check_speedup(text: str) -> None:
    if text == "max":
        return
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise UserError(f"--speedup {text!r}: give a positive number (1 = real time) or 'max'")



def _default_policy() -> str:
    from huauv_stack.companion.loader import BUNDLED_DIR
    from huauv_stack.companion.policy import POLICY_FILE

    return "bundled:sac-lstm" if (BUNDLED_DIR / "sac-lstm" / POLICY_FILE).exists() else "bba"


def _split_text(w: dict) -> str:
    st = w["steps"]
    text = f"learned policy {st['policy']} steps, BBA {st['bba']}"
    if st["hold"] or st["surface"]:
        text += f", lost-link failsafe {st['hold'] + st['surface']}"
    to_bba = sum(1 for h in w["handovers"] if h["to"] == "bba" and h["from"] == "policy")
    back = sum(1 for h in w["handovers"] if h["to"] == "policy")
    if to_bba:
        why = ", ".join(f"{k} {v}" for k, v in sorted(w["to_bba_reasons"].items(), key=lambda kv: -kv[1]))
        text += f"; hand-overs to the BBA {to_bba} ({why}), back to the policy {back}"
    if w["fault_steps"]:
        text += "; checks fired on " + ", ".join(f"{v} steps ({k})" for k, v in w["fault_steps"].items())
    if w["policy_latched"]:
        text += "; the policy was latched off"
    return text


def _plot(legs: list[dict], scenario: str, out: Path) -> list[Path]:
    from huauv_stack.learn import evaluation as ev

    paths = []
    for leg in legs:
        tr = leg["trace"]
        if tr.size == 0:
            continue
        path = out / f"{scenario}_{leg['task']}.png"
        st = leg["who_flew"]["steps"]
        ev.plot_mission(tr[:, 4:7], leg["who_flew"]["modes"], scenario, leg["task"], path,
                        f"{leg['policy']} over MAVLink SITL, {scenario} {leg['task']}: {leg['outcome']}; "
                        f"learned policy {st['policy']} steps, BBA {st['bba']}")
        paths.append(path)
    return paths


def run(args) -> int:
    from huauv_stack.companion.loader import load_nav_policy
    from huauv_stack.learn.evaluation import who_flew
    from sim.scenario import load_scenario

    sc = load_scenario(args.scenario)
    for task in ("air-water", "water-air"):
        sc.task(task)
    _check_speedup(str(args.speedup))
    policy = args.policy or _default_policy()
    try:
        learned = load_nav_policy(policy).learned  # a bad spec: one line, before anything starts
    except UserError as err:
        raise UserError(f"--policy {err}") from None
    if args.supervisor_param:
        from huauv_stack.companion.supervisor import SupervisorParams

        SupervisorParams.from_cli(args.supervisor_param)  # a bad one: one line, before anything starts
    out = output_dir(args.out, "--out")
    from firmware_bridge.link import free_udp_port  # pymavlink: only when the demo runs

    port = free_udp_port()
    py = [sys.executable, "-m", "huauv_stack.cli"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    flier = (f"{policy}, supervised (the BBA takes over on a fault),") if learned else policy
    print(f"huauv demo: {flier} flies {sc.name} air-to-water and back, through MAVLink.\n"
          f"  autopilot: huauv sitl --scenario {args.scenario} --task air-water --mavlink udpin:127.0.0.1:{port} "
          f"--speedup {args.speedup}\n"
          f"  companion: huauv fly --mavlink udpout:127.0.0.1:{port} --policy {policy} ...", flush=True)
    sitl = subprocess.Popen([*py, "sitl", "--scenario", args.scenario, "--task", "air-water", "--mavlink",
                             f"udpin:127.0.0.1:{port}", "--speedup", str(args.speedup), "--seed", str(args.seed),
                             "--quiet", "--summary-json", str(out / "sitl.json")], env=env)
    legs = []
    t_demo = time.monotonic()
    try:
        for i, task in enumerate(("air-water", "water-air")):
            target = sc.task(task).target
            print(f"\nleg {i + 1}: {task}, to {fmt_xyz(target)} m", flush=True)
            stem = out / f"leg{i + 1}_{task}"
            cmd = [*py, "fly", "--mavlink", f"udpout:127.0.0.1:{port}", "--policy", policy, "--scenario",
                   args.scenario, "--task", task, "--json", f"{stem}.json", "--trace", f"{stem}.npz",
                   "--tlog", f"{stem}.tlog"]
            for item in args.supervisor_param:
                cmd += ["--supervisor-param", item]
            if i == 0:
                cmd.append("--no-disarm")  # the second leg goes on from here
            r = subprocess.run(cmd, env=env)
            if sitl.poll() is not None:
                raise UserError(f"the SITL exited (code {sitl.returncode})")
            if not Path(f"{stem}.json").exists():
                raise UserError(f"leg {i + 1}: the navigator wrote no summary (exit code {r.returncode})")
            leg = json.loads(Path(f"{stem}.json").read_text())
            leg["task"] = task
            tr = np.load(f"{stem}.npz")["trace"] if Path(f"{stem}.npz").exists() else np.zeros((0, 11))
            leg["trace"] = tr
            leg["who_flew"] = who_flew(leg.get("supervisor", {}), len(tr), learned)
            legs.append(leg)
            if leg["outcome"] != "arrived":
                break
    finally:
        if sitl.poll() is None:
            sitl.send_signal(signal.SIGTERM)
            try:
                sitl.wait(15)
            except subprocess.TimeoutExpired:
                sitl.kill()
    wall = time.monotonic() - t_demo
    print("\nsummary")
    for leg in legs:
        speed = leg["vehicle_s"] / leg["fly_wall_s"] if leg.get("fly_wall_s") else math.nan
        dist = leg["final_distance_autopilot_m"]
        print(f"  {leg['task']:<10} {leg['outcome']:<9} t_air {leg['t_air_s']:5.1f} s"
              f"  t_water {leg['t_water_s']:5.1f} s  {leg['steps']} steps"
              f"  final distance {dist if dist is not None else math.nan:.2f} m"
              f"  EKF error <= {leg['max_ekf_error_m']:.2f} m  ({speed:.0f}x real time)")
        print(f"  {'':<10} who flew: {_split_text(leg['who_flew'])}")
    plots = _plot(legs, args.scenario, out)
    ok = len(legs) == 2 and all(leg["outcome"] == "arrived" for leg in legs)
    tot = {m: sum(leg["who_flew"]["steps"][m] for leg in legs) for m in ("policy", "bba", "hold", "surface")}
    flown = sum(tot.values())
    share = f"{100.0 * tot['policy'] / flown:.0f} %" if flown else "-"
    summary = {
        "policy": policy, "learned": learned, "scenario": args.scenario, "seed": args.seed,
        "legs_arrived": sum(leg["outcome"] == "arrived" for leg in legs), "legs": len(legs), "wall_s": round(wall, 1),
        "steps_by_mode": tot, "policy_share": round(tot["policy"] / flown, 4) if flown else None,
        "per_leg": [{"task": leg["task"], "outcome": leg["outcome"], "steps": leg["steps"],
                     "steps_by_mode": leg["who_flew"]["steps"], "to_bba_reasons": leg["who_flew"]["to_bba_reasons"],
                     "fault_steps": leg["who_flew"]["fault_steps"],
                     "handovers": leg["who_flew"]["handovers"], "policy_latched": leg["who_flew"]["policy_latched"],
                     "t_air_s": leg["t_air_s"], "t_water_s": leg["t_water_s"],
                     "final_distance_autopilot_m": leg["final_distance_autopilot_m"]} for leg in legs],
        "plots": [str(p) for p in plots],
    }
    (out / "demo.json").write_text(json.dumps(finite_json(summary), indent=1, allow_nan=False) + "\n")
    fs = tot["hold"] + tot["surface"]
    if learned:
        who = (f"the learned policy flew {tot['policy']} of {flown} steps ({share}), the BBA fallback {tot['bba']}"
               + (f", the lost-link failsafe {fs}" if fs else ""))
    else:
        who = f"{policy} flew {tot['bba']} of {flown} steps (no learned policy)"
    print(f"huauv demo: {summary['legs_arrived']}/2 legs reached the target in {wall:.1f} s wall; {who}; "
          f"plots: {', '.join(str(p) for p in plots) or 'none'}; summaries in {out}/ (demo.json)")
    return 1 if args.require_arrival and not ok else 0
