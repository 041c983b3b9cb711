"""`huauv fly` against `huauv sitl`: two real processes over loopback UDP.

- a full mission (BBA, env1 air-water) reaches the target, reported beside the in-process
  evaluation of the same policy (huauv_stack/learn/env.py, the same EKF);
- Ctrl-C leaves the vehicle holding (LOITER, still armed in the air);
- the navigator runs with mujoco and torch made unimportable (a numpy policy file).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from pymavlink import mavutil
from test_sitl import ROOT, Sitl


def _fly(port: int, *extra: str, env=None, wrapper: str | None = None, timeout=120) -> subprocess.CompletedProcess:
    args = ["fly", "--mavlink", f"udpout:127.0.0.1:{port}", *extra]
    if wrapper is None:
        cmd = [sys.executable, "-m", "huauv_stack.cli", *args]
    else:
        cmd = [sys.executable, "-c", wrapper, *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout, env=env)


def test_fly_mission_env1_air_water_reaches_target(tmp_path, policy="bba"):
    sitl = Sitl("--summary-json", str(tmp_path / "sitl.json"), speedup="30")
    try:
        out = tmp_path / "mission.json"
        trace = tmp_path / "trace.npz"
        tlog = tmp_path / "fly.tlog"
        r = _fly(sitl.port, "--policy", policy, "--scenario", "env1", "--task", "air-water", "--json", str(out),
                 "--trace", str(trace), "--tlog", str(tlog))
        assert r.returncode == 0, r.stderr[-3000:]
        m = json.loads(out.read_text())
    finally:
        sitl.close()
    st = json.loads((tmp_path / "sitl.json").read_text())
    assert st["lockstep_timeouts"] == 0  # the companion answered every step: lockstep held
    assert st["setpoints"] == m["steps"] and st["handler_errors"] == 0
    assert m["outcome"] == "arrived"
    assert m["final_distance_ekf_m"] < 0.5
    assert m["final_distance_autopilot_m"] < 0.6  # the SITL's LOCAL_POSITION_NED is ground truth
    assert m["max_ekf_error_m"] < 0.25  # the EKF, fed only from MAVLink, stayed near the truth
    sitl_total = m["t_air_s"] + m["t_water_s"]

    # the whole session is in the tlog: one stamped setpoint per step, the telemetry it used
    log = mavutil.mavlink_connection(str(tlog))
    counts: dict[str, int] = {}
    ranges_us = -1
    stale = []  # setpoints answered on ranges of another instant than their stamp
    while (msg := log.recv_match()) is not None:
        counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
        if msg.get_type() == "OBSTACLE_DISTANCE":
            ranges_us = msg.time_usec
        elif msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED" and ranges_us != msg.time_boot_ms * 1000:
            stale.append((msg.time_boot_ms, ranges_us))
    assert counts["SET_POSITION_TARGET_LOCAL_NED"] == m["steps"]
    # the lockstep snapshot comes in the boundary's own datagram, before its LOCAL_POSITION_NED:
    # every step saw the ranges of the instant it answers (deterministic, as in process)
    assert not stale, stale[:5]
    assert counts["OBSTACLE_DISTANCE"] >= m["steps"] and counts["HIGHRES_IMU"] >= 40 * m["vehicle_s"]
    tr = np.load(trace)["trace"]
    assert len(tr) == m["steps"] + 1 and np.allclose(np.diff(tr[:, 0]), 0.2, atol=1e-6)  # a step per 0.2 s

    print(f"\n{policy} env1 air-water  SITL via huauv fly: {m['outcome']}, t_air {m['t_air_s']:.1f} s, "
          f"t_water {m['t_water_s']:.1f} s, {m['steps']} steps, {m['wall_s']:.1f} s wall ({sitl_total:.1f} s)")


def _sitl_mission_s(policy: str, out) -> float:
    sitl = Sitl(speedup="30")
    try:
        r = _fly(sitl.port, "--policy", policy, "--scenario", "env1", "--task", "air-water", "--quiet", "--json",
                 str(out))
        assert r.returncode == 0, r.stderr[-3000:]
        m = json.loads(out.read_text())
    finally:
        sitl.close()
    assert m["outcome"] == "arrived"
    return m["t_air_s"] + m["t_water_s"]


@pytest.mark.slow
def test_fly_mission_time_matches_in_process(tmp_path):
    """Same policy, same task, same EKF, over MAVLink and in process: the median mission times of
    five missions each agree to 15 %. Outside `make test` (slow: ten missions). The BBA's mission
    over MAVLink used to scatter from 37 to 86 s (five runs: 46.8, 47.0, 54.2, 69.6, 85.8 s)
    while the in-process trials take 45.6-48.6 s: the lockstep snapshot (OBSTACLE_DISTANCE of
    the boundary instant) went out after the boundary's LOCAL_POSITION_NED, so the navigator
    often answered on the 5 Hz stream's ranges, up to 0.18 s old, and its contour following
    dithered. With the snapshot in the boundary's own datagram (streams.send_due), five runs
    gave 45.0-48.8 s (median 46.2) against 45.6-48.6 s (46.8) in process. What still differs
    from run to run is the noise draw: the pre-flight phase runs on the wall clock before
    lockstep starts, so each mission begins at another vehicle time."""
    from huauv_stack.learn.evaluation import run_trial

    sitl = sorted(_sitl_mission_s("bba", tmp_path / f"m{i}.json") for i in range(5))
    inproc = sorted(r.t_air_s + r.t_water_s for r in (run_trial("bba", "env1", "air-water", i, "ekf")
                                                       for i in range(5)))
    print(f"\nBBA env1 air-water mission time over MAVLink {sitl} s, in process {inproc} s")
    assert abs(sitl[2] - inproc[2]) <= 0.15 * inproc[2]


def test_fly_bba_glide_flies_the_glide_variant(tmp_path):
    """`--policy bba-glide` flies the glide variant itself under the supervisor (it used to crash,
    then to fly the supervisor's default fallback, the paper's BBA). Told apart by the path, not
    the time (SITL mission times scatter, docs in test_fly_mission_time_matches_in_process): the
    paper's BBA holds its altitude until it is over the target and then goes straight down; the
    glide descends on the way, so it is below 2 m (from 2.5 m) while still over 1 m away."""
    sitl = Sitl(speedup="30")
    try:
        out, trace = tmp_path / "mission.json", tmp_path / "trace.npz"
        r = _fly(sitl.port, "--policy", "bba-glide", "--scenario", "env1", "--task", "air-water", "--json", str(out),
                 "--trace", str(trace))
        assert r.returncode == 0, r.stderr[-3000:]
        m = json.loads(out.read_text())
    finally:
        sitl.close()
    tr = np.load(trace)["trace"]
    ap = tr[:, 4:7]  # the autopilot's position (ground truth on the SITL), world ENU
    horiz = np.hypot(ap[:, 0] - m["target"][0], ap[:, 1] - m["target"][1])
    gliding = (horiz > 1.0) & (ap[:, 2] < 2.0)
    print(f"\nbba-glide over MAVLink: {m['outcome']} in {m['t_air_s'] + m['t_water_s']:.1f} s; "
          f"{int(gliding.sum())} steps below 2 m while over 1 m from the target")
    assert m["outcome"] == "arrived" and m["policy"] == "bba-glide"
    assert gliding.any()


def test_fly_ctrl_c_leaves_the_vehicle_holding(tmp_path):
    """SIGINT timed on the navigator's own progress output (vehicle time >= 2 s of the mission,
    so it is flying, in the air), after checking the process still runs: no race with a
    monitor link's backlog or with a mission that has already ended."""
    import re
    import threading

    sitl = Sitl(speedup="4", lockstep=False)
    try:
        proc = subprocess.Popen([sys.executable, "-m", "huauv_stack.cli", "fly", "--mavlink",
                                 f"udpout:127.0.0.1:{sitl.port}", "--policy", "bba", "--scenario", "env1", "--task",
                                 "air-water", "--tlog", str(tmp_path / "f.tlog")],
                                cwd=ROOT, stderr=subprocess.PIPE, text=True)
        lines: list[str] = []
        flying = threading.Event()

        def read():
            for line in proc.stderr:
                lines.append(line)
                m = re.match(r"step\s+\d+\s+t\s+([\d.]+) s", line)
                if m and float(m.group(1)) >= 2.0:
                    flying.set()

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        assert flying.wait(120.0), "".join(lines)[-2000:]
        assert proc.poll() is None, "the mission ended before the signal: " + "".join(lines)[-2000:]
        proc.send_signal(signal.SIGINT)
        proc.wait(30)
        reader.join(10)
        err = "".join(lines)
        assert proc.returncode == 130, err[-2000:]
        assert "interrupted" in err and "Traceback" not in err
        v = sitl.v
        # the monitor link was not read during the mission: its backlog is old. The ACK of a
        # request comes after all of it, and the HEARTBEAT that follows the ACK is of now.
        assert v.request_message(0) == 0
        v.heartbeat = None
        v.wait_heartbeat(10.0)
        assert v.custom_mode == 5, "not LOITER after Ctrl-C"
        assert v.armed, v.position_enu_m()  # in the air: the disarm was refused, it holds
        t = v.vehicle_time_s
        sitl.wait_vehicle_time(t + 4.0)
        hold = np.array([p for p in sitl.pos if t + 2.0 <= p[0] <= t + 4.0])
        assert np.abs(hold[:, 4:7]).max() < 0.05 and np.ptp(hold[:, 1:4], axis=0).max() < 0.05
    finally:
        sitl.close()


_NO_MUJOCO_NO_TORCH = """
import sys

class Absent:  # as if neither package were installed
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("mujoco", "torch"):
            raise ImportError(f"No module named {name!r} (blocked by the test)")
        return None

sys.meta_path.insert(0, Absent())
from huauv_stack.cli import main
code = main(sys.argv[1:])
assert "mujoco" not in sys.modules and "torch" not in sys.modules
sys.exit(code)
"""


def test_fly_runs_without_mujoco_and_torch(tmp_path):
    from huauv_stack.learn.agents.common import save_policy

    rng = np.random.default_rng(0)
    h = 32
    params = {"body.0.weight": rng.normal(0, 0.2, (h, 26)), "body.0.bias": np.zeros(h),
              "body.2.weight": rng.normal(0, 0.2, (h, h)), "body.2.bias": np.zeros(h),
              "mean.weight": rng.normal(0, 0.2, (3, h)), "mean.bias": np.zeros(3)}
    pol = tmp_path / "random-mlp.npz"
    save_policy(pol, params, {"algo": "random-mlp", "arch": "mlp", "window": 1, "obs_dim": 26, "act_dim": 3,
                              "obs_offset": [0.0] * 26, "obs_scale": [0.1] * 26})
    sitl = Sitl(speedup="10")
    try:
        out = tmp_path / "m.json"
        env = {**os.environ, "PYTHONPATH": ROOT}
        r = _fly(sitl.port, "--policy", str(pol), "--target", "1.0,-1.0,2.0", "--max-steps", "10", "--json", str(out),
                 "--tlog", str(tmp_path / "f.tlog"), env=env, wrapper=_NO_MUJOCO_NO_TORCH)
        assert "ImportError" not in r.stderr and "Traceback" not in r.stderr, r.stderr[-3000:]
        m = json.loads(out.read_text())
    finally:
        sitl.close()
    assert m["outcome"] in ("timeout", "collision", "arrived")
    assert m["steps"] >= 1


def test_fly_bad_arguments_are_one_line_errors():
    for extra, what in ((["--target", "1,2"], "--target"), (["--policy", "/no/such/policy.npz", "--target", "0,0,1"],
                                                             "--policy")):
        t0 = time.monotonic()
        r = _fly(9, *extra)
        assert r.returncode == 2 and what in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert r.stderr.strip().count("\n") == 0 and time.monotonic() - t0 < 30


@pytest.mark.parametrize("yaw", ["rate"])
def test_fly_yaw_rate_mode_sends_0x05c7(tmp_path, yaw):
    """The issue's velocity + yaw-rate setpoints (type_mask 0x05C7) on request."""
    sitl = Sitl(speedup="20")
    try:
        tlog = tmp_path / "f.tlog"
        _fly(sitl.port, "--policy", "bba", "--scenario", "env1", "--task", "air-water", "--max-steps", "20",
             "--yaw", yaw, "--tlog", str(tlog))
    finally:
        sitl.close()
    log = mavutil.mavlink_connection(str(tlog))
    masks = set()
    while (msg := log.recv_match(type="SET_POSITION_TARGET_LOCAL_NED")) is not None:
        masks.add((msg.type_mask, msg.coordinate_frame))
    assert masks == {(0x05C7, 8)}
