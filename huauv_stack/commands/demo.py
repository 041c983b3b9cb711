"""`huauv demo`: the main job. `huauv sitl` and `huauv fly` as two processes over loopback UDP
MAVLink: the navigator flies env2 air-to-water, then water-to-air from where it ended, with a
live progress line; at the end a summary and trajectory plots (out/demo/).

The policy is the bundled SAC-LSTM when it is bundled, else the behaviour-based navigator (BBA).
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

from huauv_stack.errors import UserError


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="the main job: SITL + navigator over MAVLink, env2 air-to-water and back")
    p.add_argument("--scenario", default="env2")
    p.add_argument("--policy", default=None, help="default: bundled:sac-lstm if bundled, else bba")
    p.add_argument("--speedup", default="10", help="SITL speed (1 = real time, 'max'); lockstep when not 1")
    p.add_argument("--out", default="out/demo", help="folder for the plots, tlogs and summaries")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)



def _default_policy() -> str:
    from huauv_stack.companion.loader import BUNDLED_DIR
    from huauv_stack.companion.policy import POLICY_FILE

    return "bundled:sac-lstm" if (BUNDLED_DIR / "sac-lstm" / POLICY_FILE).exists() else "bba"


def _plot(legs: list[dict], scenario: str, out: Path) -> list[Path]:
    from huauv_stack.learn import evaluation as ev

    paths = []
    for leg in legs:
        tr = leg["trace"]
        if tr.size == 0:
            continue
        res = ev.TrialResult(success=leg["outcome"] == "arrived", collision=leg["outcome"] == "collision",
                             timeout=leg["outcome"] == "timeout", t_air_s=leg["t_air_s"],
                             t_water_s=leg["t_water_s"], steps=leg["steps"], trajectory_m=tr[:, 4:7])
        path = out / f"{scenario}_{leg['task']}.png"
        ev.plot_trajectories([res], scenario, leg["task"], path,
                             f"{leg['policy']} over MAVLink SITL, {scenario} {leg['task']}: {leg['outcome']}")
        paths.append(path)
    return paths


def run(args) -> int:
    from sim.scenario import load_scenario

    sc = load_scenario(args.scenario)
    for task in ("air-water", "water-air"):
        sc.task(task)
    policy = args.policy or _default_policy()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from firmware_bridge.link import free_udp_port  # pymavlink: only when the demo runs

    port = free_udp_port()
    py = [sys.executable, "-m", "huauv_stack.cli"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    print(f"huauv demo: {policy} flies {sc.name} air-to-water and back, through MAVLink.\n"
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
            print(f"\nleg {i + 1}: {task}, to {tuple(target)}", flush=True)
            stem = out / f"leg{i + 1}_{task}"
            cmd = [*py, "fly", "--mavlink", f"udpout:127.0.0.1:{port}", "--policy", policy, "--scenario",
                   args.scenario, "--task", task, "--json", f"{stem}.json", "--trace", f"{stem}.npz",
                   "--tlog", f"{stem}.tlog"]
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
        print(f"  {leg['task']:<10} {leg['outcome']:<9} t_air {leg['t_air_s']:5.1f} s"
              f"  t_water {leg['t_water_s']:5.1f} s  {leg['steps']} steps"
              f"  final distance {leg['final_distance_autopilot_m']:.2f} m"
              f"  EKF error <= {leg['max_ekf_error_m']:.2f} m  ({speed:.0f}x real time)")
    plots = _plot(legs, args.scenario, out)
    ok = len(legs) == 2 and all(leg["outcome"] == "arrived" for leg in legs)
    print(f"huauv demo: {sum(leg['outcome'] == 'arrived' for leg in legs)}/2 legs reached the target in "
          f"{wall:.1f} s wall; plots: {', '.join(str(p) for p in plots) or 'none'}; tlogs and summaries in {out}/")
    return 0 if ok else 1
