"""Simulator throughput: full physics at 500 Hz with medium forces, the inner-loop controller
hook at the control rate (100 Hz), and the 20-beam range sensing at 5 Hz, over 0.2 s steps."""

from __future__ import annotations

import statistics
import time

import numpy as np


def _hook(sim):
    try:
        from controllers.geometric import GeometricController  # the real inner loop
        from controllers.types import VelocitySetpoint
    except ImportError:  # before the controllers land: hold the last command
        return None, "none"
    ctrl = GeometricController(sim.p)
    sp = VelocitySetpoint(velocity_mps=np.array([0.1, 0.0, 0.0]), yaw_rate_radps=0.0)
    dt = sim.dt_ctrl_s

    def fn(state, t):
        cmd, _status = ctrl.update(state, sp, dt)
        return cmd

    return fn, "geometric"


def run(quick: bool = False) -> dict:
    from sim.scenario import load_scenario
    from sim.simulator import SimConfig, Simulator

    sim = Simulator(load_scenario("env1"), SimConfig(nav_sensors=False))
    hook, hook_name = _hook(sim)
    steps = 100 if quick else 500
    rates = []
    for _ in range(3 if quick else 5):
        sim.reset((0.0, 0.0, 2.5))
        sim.set_controller(hook)
        t0 = time.perf_counter()
        for _ in range(steps):
            sim.step(0.2)
            sim.obs_ranges()
        rates.append(steps / (time.perf_counter() - t0))
    env_steps = statistics.median(rates)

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
        "inner_loop": hook_name,
        "paper_gazebo_real_time_factor": 1.0,
    }
