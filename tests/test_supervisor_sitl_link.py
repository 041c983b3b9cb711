"""The lost-link failsafe through real processes: `huauv fly` reaches `huauv sitl` (real time)
through a UDP relay that, for 10 s, drops every datagram from the autopilot to the companion
(the downlink fails, the uplink works, as a radio or tether fault can). The navigator holds,
then surfaces, then holds at the surface, all on its own failsafe setpoints; when telemetry
comes back, the BBA flies on. The vehicle's ground truth comes straight from the SITL (a second
MAVLink client that is not behind the relay), timed against the failsafe's setpoints in the
navigator's tlog (both wall clock). Default supervisor parameters."""

from __future__ import annotations

import json
import select
import socket
import subprocess
import sys
import threading
import time

import numpy as np
from pymavlink import mavutil
from test_sitl import ROOT, Sitl
from test_supervisor_sitl import goal_onnx  # noqa: F401  (fixture)


class DownlinkCut:
    """navigator <-> relay <-> SITL over loopback UDP; `cut` drops the SITL -> navigator side."""

    def __init__(self, sitl_port: int):
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.port = self.front.getsockname()[1]
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.connect(("127.0.0.1", sitl_port))
        self.client = None
        self.cut = False
        self.dropped = 0
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop:
            ready, _, _ = select.select([self.front, self.back], [], [], 0.05)
            for s in ready:
                try:
                    if s is self.front:
                        data, self.client = self.front.recvfrom(65535)
                        self.back.send(data)
                    else:
                        data = self.back.recv(65535)
                        if self.cut:
                            self.dropped += 1
                        elif self.client is not None:
                            self.front.sendto(data, self.client)
                except OSError:
                    pass

    def close(self) -> None:
        self._stop = True
        self._thread.join(2.0)
        self.front.close()
        self.back.close()


def test_downlink_outage_holds_then_surfaces_then_the_bba_flies_on(tmp_path, goal_onnx):  # noqa: F811
    cut_s = 10.0  # 1.5 s to declare the link lost, 2 s hold, about 4 s climb, the rest held at the surface
    sitl = Sitl(speedup="1", task="water-air")  # real time: the failsafe runs on wall time
    relay = DownlinkCut(sitl.port)
    truth: list[tuple[float, float, float, float, float, float]] = []  # wall, t, up, v_north, v_east, v_up
    rec = sitl.v.on_message

    def on_message(m):
        rec(m)
        if m.get_type() == "LOCAL_POSITION_NED":
            truth.append((time.time(), m.time_boot_ms * 1e-3, -m.z, m.vx, m.vy, -m.vz))

    sitl.v.on_message = on_message
    out = tmp_path / "mission.json"
    cmd = [sys.executable, "-m", "huauv_stack.cli", "fly", "--mavlink", f"udpout:127.0.0.1:{relay.port}",
           "--policy", str(goal_onnx), "--scenario", "env1", "--task", "water-air", "--max-steps", "60",
           "--json", str(out), "--tlog", str(tmp_path / "fly.tlog")]
    proc = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        v = sitl.v
        v.wait_for(lambda: v.armed and v.custom_mode == 4, 60.0, "the navigator to arm in GUIDED")
        sitl.wait_vehicle_time(v.vehicle_time_s + 1.0)  # 1 s of flight: climbing, under water
        relay.cut = True
        c0 = time.time()
        while time.time() < c0 + cut_s:
            v.poll(0.02)
        relay.cut = False
        c1 = time.time()
        while proc.poll() is None and time.time() < c1 + 60:
            v.poll(0.02)
        err = proc.communicate(timeout=30)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
        relay.close()
        sitl.close()
    m = json.loads(out.read_text())
    sup = m["supervisor"]
    tos = [s["to"] for s in sup["switches"]]
    print(f"\ndownlink cut {cut_s:g} s: {relay.dropped} datagrams dropped, {m['failsafe_setpoints']} failsafe "
          f"setpoints; switches {[(s['to'], s['reasons'][0]) for s in sup['switches']]}; outcome {m['outcome']}")
    assert "Traceback" not in err, err[-3000:]
    assert m["outcome"] in ("timeout", "arrived") and m["steps"] >= 40  # it flew on after the outage
    assert tos[:4] == ["hold", "surface", "hold", "bba"], tos
    assert sup["switches"][0]["reasons"][0].startswith("link_lost")
    assert sup["switches"][2]["reasons"][0].startswith("surfaced")
    assert sup["switches"][3]["reasons"][0].startswith("link restored")
    fs = (cut_s - 1.5) / 0.2  # failsafe setpoints at 5 Hz of wall time after 1.5 s of silence
    assert 0.6 * fs <= m["failsafe_setpoints"] <= fs + 2

    # the failsafe's setpoints in the tlog: unstamped (time_boot_ms 0), hold (vz 0) or climb (vz < 0)
    log = mavutil.mavlink_connection(str(tmp_path / "fly.tlog"))
    sent = []
    while (msg := log.recv_match(type="SET_POSITION_TARGET_LOCAL_NED")) is not None:
        if msg.time_boot_ms == 0:
            sent.append((msg._timestamp, msg.vx, msg.vz))
    sent = np.array(sent)
    assert len(sent) == m["failsafe_setpoints"] and np.all(sent[:, 1] == 0.0)
    climb = sent[:, 2] < 0
    i_climb = int(np.argmax(climb))
    i_top = i_climb + int(np.argmin(climb[i_climb:]))  # the first hold after the climb
    assert np.all(~climb[:i_climb]) and np.all(climb[i_climb:i_top]) and np.all(~climb[i_top:])
    hold0, climb0, top, last = sent[0, 0], sent[i_climb, 0], sent[i_top, 0], sent[-1, 0]
    assert 1.8 <= climb0 - hold0 <= 2.2  # lost_hold_s
    assert np.allclose(sent[climb, 2], -0.25)  # climbing at surface_climb_mps (NED: up is negative)

    tr = np.array(truth)
    wall, up, speed, v_up = tr[:, 0], tr[:, 2], np.linalg.norm(tr[:, 3:6], axis=1), tr[:, 5]

    def window(a, b):
        return (wall >= a) & (wall <= b)

    assert up[np.searchsorted(wall, hold0)] < -0.2  # under water when the failsafe began
    hold = window(climb0 - 0.7, climb0)  # stopped within 1.3 s of the first hold setpoint
    assert hold.sum() > 10 and speed[hold].max() < 0.06
    # climbing all the way at about the commanded 0.25 m/s (slower for a moment through the surface)
    climbing = window(climb0 + 0.8, top)
    assert climbing.sum() > 20 and v_up[climbing].min() > 0.1 and 0.2 <= v_up[climbing].mean() <= 0.3
    held = window(last - 0.6, last)  # the end of the outage: holding, out of the water
    assert held.sum() > 10 and 0.2 <= up[held].min() and up[held].max() <= 0.9 and speed[held].max() < 0.1
