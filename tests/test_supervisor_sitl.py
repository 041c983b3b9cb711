"""The supervisor through `huauv sitl` + `huauv fly`, two real processes over loopback UDP: an
exported ONNX policy, run by onnxruntime in a navigator with torch and mujoco unimportable,
fails at step 30 (`--inject-fault nan@30`); the BBA takes over on that step and the mission
reaches the env1 air-water target. Without the supervisor the same fault ends the mission in
hold."""

from __future__ import annotations

import json
import os
import sys

import numpy as np
import pytest
from pymavlink import mavutil
from test_sitl import ROOT, Sitl
from test_sitl_fly import _NO_MUJOCO_NO_TORCH, _fly
from test_supervisor_mission import write_go_to_goal_policy


@pytest.fixture(scope="module")
def goal_onnx(tmp_path_factory):
    """The go-to-goal policy of test_supervisor_mission, as a policy file, exported to ONNX."""
    import subprocess

    d = tmp_path_factory.mktemp("onnx")
    write_go_to_goal_policy(d / "go-to-goal.npz")
    r = subprocess.run([sys.executable, "-m", "huauv_stack.cli", "export", "--policy", str(d / "go-to-goal.npz"),
                        "--out", str(d / "go-to-goal.onnx")], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return d / "go-to-goal.onnx"


def _mission(tmp_path, policy, *extra, speedup="30"):
    sitl = Sitl("--summary-json", str(tmp_path / "sitl.json"), speedup=speedup)
    try:
        out, tlog = tmp_path / "mission.json", tmp_path / "fly.tlog"
        env = {**os.environ, "PYTHONPATH": ROOT}
        r = _fly(sitl.port, "--policy", str(policy), "--scenario", "env1", "--task", "air-water", "--json", str(out),
                 "--tlog", str(tlog), *extra, env=env, wrapper=_NO_MUJOCO_NO_TORCH)
        assert "Traceback" not in r.stderr and "ImportError" not in r.stderr, r.stderr[-3000:]
        m = json.loads(out.read_text())
    finally:
        sitl.close()
    return r, m, json.loads((tmp_path / "sitl.json").read_text()), tlog


def test_fly_onnx_policy_fails_at_step_30_the_bba_takes_over_and_arrives(tmp_path, goal_onnx):
    r, m, st, tlog = _mission(tmp_path, goal_onnx, "--inject-fault", "nan@30")
    sup = m["supervisor"]
    print(f"\nhuauv fly (ONNX go-to-goal, nan@30): {m['outcome']} in {m['t_air_s'] + m['t_water_s']:.1f} s "
          f"vehicle ({m['steps']} steps, {m['wall_s']:.1f} s wall); switches {sup['switches']}")
    assert r.returncode == 0 and m["outcome"] == "arrived"
    assert m["final_distance_autopilot_m"] < 0.6  # ground truth from the SITL
    assert sup["enabled"] and len(sup["switches"]) == 1
    sw = sup["switches"][0]
    assert (sw["step"], sw["from"], sw["to"]) == (30, "policy", "bba")
    assert sw["reasons"][0].startswith("policy_invalid: not finite")
    assert sup["steps_in_mode"]["policy"] == 30 and sup["steps_in_mode"]["bba"] == m["steps"] - 30
    assert "policy -> bba: policy_invalid" in r.stderr  # logged when it happened
    assert st["lockstep_timeouts"] == 0 and st["setpoints"] == m["steps"] and m["failsafe_setpoints"] == 0
    # the setpoints in the tlog never carry a NaN: the NaN never left the companion
    log = mavutil.mavlink_connection(str(tlog))
    n = 0
    while (msg := log.recv_match(type="SET_POSITION_TARGET_LOCAL_NED")) is not None:
        assert np.isfinite([msg.vx, msg.vy, msg.vz, msg.yaw, msg.yaw_rate]).all()
        n += 1
    assert n == m["steps"]


def test_fly_without_supervisor_the_fault_ends_the_mission_in_hold(tmp_path, goal_onnx):
    r, m, _st, _tlog = _mission(tmp_path, goal_onnx, "--inject-fault", "nan@30", "--no-supervisor")
    assert r.returncode == 1 and m["outcome"] == "policy_fault" and m["steps"] == 30
    assert m["supervisor"] == {"enabled": False}
    assert "exit: hold (LOITER) -> MAV_RESULT 0" in r.stderr
