"""Simulator real-time factor against bare MuJoCo on the same scene, in the same run.

    flock /tmp/huauv-cpu.lock .venv/bin/python benchmarks/sim_vs_bare.py [--reps 7] [--steps 150]

"sim": what `huauv bench sim` times (huauv_stack/benches/sim.py, navigation sensors off as
there: the crossing mission, medium forces, the geometric controller's C at 100 Hz, the 20
ranges every 0.2 s step). "bare": the same
compiled scene stepped by mujoco.mj_step alone (100 physics steps per 0.2 s, hover thrust in
ctrl, nothing else). Reps alternate so machine load hits both alike; medians are printed, with
the ratio sim / bare (issue 12: at least 0.75, and the sim at least 600x real time).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import mujoco


def bare_rtf(sim, steps: int) -> float:
    m, d = sim.m, mujoco.MjData(sim.m)
    mujoco.mj_resetData(m, d)
    d.qpos[0:3] = (0.0, 0.0, 0.6)
    d.ctrl[:] = sim.p.weight_n / 4.0
    n = int(round(0.2 / m.opt.timestep))
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d, nstep=n)
    return steps * 0.2 / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--steps", type=int, default=150, help="0.2 s steps per rep")
    a = ap.parse_args()
    from huauv_stack.benches.sim import _hook_factory, _rep
    from sim.scenario import load_scenario
    from sim.simulator import SimConfig, Simulator

    sim = Simulator(load_scenario("env1"), SimConfig(nav_sensors=False))  # as the bench
    make, hook_cls = _hook_factory()
    ctrl, setpoints = make(sim)
    _rep(sim, ctrl, setpoints, hook_cls, 10)  # warm up
    sims, bares = [], []
    for _ in range(a.reps):
        sims.append(_rep(sim, ctrl, setpoints, hook_cls, a.steps) * 0.2)
        bares.append(bare_rtf(sim, a.steps))
    s, b = statistics.median(sims), statistics.median(bares)
    print(json.dumps({"sim_backend": sim.backend, "real_time_factor": round(s, 1),
                      "bare_mujoco_real_time_factor": round(b, 1), "ratio_to_bare": round(s / b, 3),
                      "sim_reps": [round(x, 1) for x in sims], "bare_reps": [round(x, 1) for x in bares]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
