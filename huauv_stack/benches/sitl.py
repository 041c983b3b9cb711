"""SITL over MAVLink loopback: two processes, as `huauv demo` runs them.

lockstep_speedup: vehicle seconds per wall second of a whole mission (BBA, env1 air-water)
  flown by the companion-side navigator (huauv fly's Navigator: telemetry decoding, EKF,
  policy, one stamped setpoint per 0.2 s) against `huauv sitl --speedup max` in lockstep, with
  the default telemetry (ATTITUDE, LOCAL_POSITION_NED, HIGHRES_IMU, SCALED_PRESSURE at 50 Hz,
  GPS at 10 Hz, ranges at 5 Hz). Both processes share this machine's cores.
cpu_ms_per_step: CPU milliseconds per 0.2 s step of that mission, {"sitl": the SITL process in
  GUIDED (its --summary-json mode_cpu_s), "navigator": the navigator's stepping loop}: what the
  two processes cost whatever else runs on the cores (the speedup is wall time, so it also
  depends on the load; on a shared machine quote both).
lockstep_speedup_minimal_companion: the same SITL with a companion that only parses the
  telemetry and answers each step with a stamped hover setpoint (the SITL's own ceiling).
setpoint_latency_ms: real-time SITL (--speedup 1, the vehicle case); median wall time from
  sending SET_POSITION_TARGET_LOCAL_NED to receiving the POSITION_TARGET_LOCAL_NED the SITL
  emits at the control tick that actuates it (so: the wait for the next 100 Hz tick, the
  processing, and two loopback hops). One control tick is 10 ms.
"""

from __future__ import annotations

import json
import math
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from firmware_bridge.link import free_udp_port

ROOT = Path(__file__).resolve().parents[2]



class _Sitl:
    def __init__(self, speedup: str, *extra: str):
        from firmware_bridge.companion import VehicleLink

        self.port = free_udp_port()
        fd, self.summary_path = tempfile.mkstemp(prefix="huauv-bench-sitl-", suffix=".json")
        os.close(fd)
        self.summary: dict = {}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "huauv_stack.cli", "sitl", "--mavlink", f"udpin:127.0.0.1:{self.port}",
             "--speedup", speedup, "--quiet", "--summary-json", self.summary_path, *extra], cwd=ROOT,
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        self.v = VehicleLink(f"udpout:127.0.0.1:{self.port}", source_system=255, source_component=190)
        self.v.wait_heartbeat(60.0)

    def close(self) -> None:
        self.v.close()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        try:
            with open(self.summary_path) as f:
                self.summary = json.load(f)
        except (OSError, ValueError):
            self.summary = {}
        finally:
            os.unlink(self.summary_path)


def mission_speedup() -> dict:
    from huauv_stack.companion.loader import load_nav_policy
    from huauv_stack.companion.navigator import Navigator
    from sim.scenario import load_scenario

    target = load_scenario("env1").task("air-water").target
    s = _Sitl("max")
    cpu: dict[str, float] = {}
    try:
        nav = Navigator(s.v, load_nav_policy("bba"), target, 0.0, "tank", "angle", 500, 1.0, 5.0)
        fly = nav._fly

        def timed_fly():  # the navigator's CPU over its stepping loop (what fly_wall_s times)
            c0 = time.process_time()
            try:
                fly()
            finally:
                cpu["navigator"] = time.process_time() - c0

        nav._fly = timed_fly
        r = nav.run()
    finally:
        s.close()
    steps = max(r.steps, 1)
    sitl_cpu = s.summary.get("mode_cpu_s", {}).get("GUIDED")
    return {"outcome": r.outcome, "vehicle_s": r.vehicle_s, "wall_s": r.fly_wall_s,
            "speedup": round(r.vehicle_s / r.fly_wall_s, 1) if r.fly_wall_s > 0 else None,
            "cpu_ms_per_step": {"sitl": round(sitl_cpu / steps * 1e3, 2) if sitl_cpu is not None else None,
                                "navigator": round(cpu.get("navigator", math.nan) / steps * 1e3, 2)}}


def minimal_companion_speedup(vehicle_s: float) -> float:
    s = _Sitl("max")
    v = s.v
    try:
        assert v.set_mode("GUIDED") == 0 and v.arm() == 0
        t0 = None
        wall0 = time.monotonic()
        while True:
            v.poll(0.05)
            m = v.last.get("LOCAL_POSITION_NED")
            if m is None:
                continue
            t = m.time_boot_ms * 1e-3
            if t0 is None:
                t0, nxt, wall0 = t, t, time.monotonic()
            if t >= nxt - 1e-6:
                v.send_velocity((0.0, 0.0, 0.0), stamp_s=t)
                v.measurements.clear()
                nxt = t + 0.2
                if t - t0 >= vehicle_s:
                    return round((t - t0) / (time.monotonic() - wall0), 1)
    finally:
        s.close()


def setpoint_latency(samples: int) -> dict:
    s = _Sitl("1")
    v = s.v
    lat = []
    try:
        assert v.set_mode("GUIDED") == 0 and v.arm() == 0
        rng = np.random.default_rng(0)
        for k in range(samples):
            vx = 0.001 * (k % 200 + 1)
            time.sleep(float(rng.uniform(0.0, 0.02)))  # a random phase against the 10 ms tick
            v.poll()
            t_send = time.monotonic()
            v.send_velocity((vx, 0.0, 0.0))
            got = None
            while got is None and time.monotonic() - t_send < 1.0:
                for m in v.link.poll():
                    if m.get_type() == "POSITION_TARGET_LOCAL_NED" and abs(m.vx - vx) < 1e-6:
                        got = time.monotonic()
                        break
                else:
                    v.link.wait(0.0005)
            if got is not None:
                lat.append((got - t_send) * 1e3)
    finally:
        s.close()
    lat.sort()
    return {"median": round(statistics.median(lat), 2), "p95": round(lat[int(0.95 * (len(lat) - 1))], 2),
            "max": round(lat[-1], 2), "n": len(lat)}


def run(quick: bool = False) -> dict:
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    mission = mission_speedup()
    minimal = minimal_companion_speedup(10.0 if quick else 40.0)
    lat = setpoint_latency(30 if quick else 200)
    return {
        "lockstep_speedup": mission["speedup"],
        "cpu_ms_per_step": mission["cpu_ms_per_step"],
        "lockstep_speedup_minimal_companion": minimal,
        "setpoint_latency_ms": lat["median"],
        "setpoint_latency_p95_ms": lat["p95"],
        "setpoint_latency_max_ms": lat["max"],
        "latency_samples": lat["n"],
        "control_tick_ms": 10.0,
        "mission": f"bba env1 air-water: {mission['outcome']}, {mission['vehicle_s']} s vehicle in "
                   f"{mission['wall_s']} s wall",
        "telemetry_hz": 50,
        "cores": os.cpu_count(),
    }
