"""Simulator throughput: full physics at 500 Hz with medium forces, the geometric controller as
the inner loop at the control rate (100 Hz), and the 20-beam range sensing at 5 Hz, over 0.2 s
steps, on one core.

The flight is a repeating 20 s mission that exercises both media: in air at 0.6 m, down
through the surface to about 0.6 m deep, a spell underwater, back up and out, circling the
tank centre all the while (clear of the columns and walls). The default simulator backend (the
C kernel of sim.fast when built) is measured, and the numpy reference path in the same run for
the ratio; reps alternate between the two so machine load hits both alike.
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

MISSION_STEPS = 100  # one 20 s cycle


def mission_setpoint(k: int):
    """(world velocity, yaw rate) for step k of the repeating mission."""
    phase = k % MISSION_STEPS
    vz = -0.25 if phase < 24 else 0.0 if phase < 44 else 0.25 if phase < 68 else 0.0
    a = 0.05 * k  # circle of radius 0.15 / 0.25 = 0.6 m
    return np.array([0.15 * math.cos(a), 0.15 * math.sin(a), vz]), 0.1


def _hook_factory():
    from controllers.geometric import GeometricController
    from controllers.types import VelocitySetpoint
    from sim.fast import ControllerHook

    def make(sim):
        ctrl = GeometricController(sim.p)
        setpoints = [VelocitySetpoint(v, yaw_rate_radps=r)
                     for v, r in (mission_setpoint(k) for k in range(MISSION_STEPS * 5))]
        return ctrl, setpoints

    return make, ControllerHook


def _rep(sim, ctrl, setpoints, hook_cls, steps: int) -> float:
    sim.reset((0.0, 0.0, 0.6))
    ctrl.reset()
    dt = sim.dt_ctrl_s
    t0 = time.perf_counter()
    for k in range(steps):
        # a new setpoint and hook every step, as the env makes them
        sim.set_controller(hook_cls(ctrl, setpoints[k % len(setpoints)], dt))
        sim.step(0.2)
        sim.obs_ranges()
    return steps / (time.perf_counter() - t0)


def run(quick: bool = False) -> dict:
    from sim.scenario import load_scenario
    from sim.simulator import SimConfig, Simulator

    scn = load_scenario("env1")
    make, hook_cls = _hook_factory()
    sim = Simulator(scn, SimConfig(nav_sensors=False))
    ref = Simulator(scn, SimConfig(nav_sensors=False, backend="numpy"))
    ctrl, sps = make(sim)
    ref_ctrl, ref_sps = make(ref)
    steps = MISSION_STEPS if quick else 5 * MISSION_STEPS
    rates, ref_rates = [], []
    _rep(sim, ctrl, sps, hook_cls, 10)  # warm up
    for _ in range(3 if quick else 7):
        rates.append(_rep(sim, ctrl, sps, hook_cls, steps))
        ref_rates.append(_rep(ref, ref_ctrl, ref_sps, hook_cls, MISSION_STEPS))
    env_steps = statistics.median(rates)
    ref_steps = statistics.median(ref_rates)

    def per_call_us(fn, n):
        ts = []
        for _ in range(n):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        return statistics.median(ts) * 1e6

    sim.reset((0.0, 0.0, 2.5))
    lidar = per_call_us(lambda: sim.lidar_scan(full=True), 50 if quick else 300)
    sim.reset((0.0, 0.0, -0.8))
    sonar = per_call_us(lambda: sim.sonar_scan(full=True, image=True), 20 if quick else 100)
    return {
        "env_steps_per_s": round(env_steps, 1),
        "real_time_factor": round(env_steps * 0.2, 1),
        "lidar_scan_us": round(lidar, 1),
        "sonar_scan_us": round(sonar, 1),
        "control_hz": sim.config.control_hz,
        "inner_loop": f"geometric ({ctrl.backend})",
        "sim_backend": sim.backend,
        "numpy_path_env_steps_per_s": round(ref_steps, 1),
        "numpy_path_real_time_factor": round(ref_steps * 0.2, 1),
        "speedup_vs_numpy_path": round(env_steps / ref_steps, 2),
        "env_steps_per_s_reps": [round(r, 1) for r in rates],
        "paper_gazebo_real_time_factor": 1.0,
    }
