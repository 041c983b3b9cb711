"""MAVProxy (the ground station from PyPI) drives `huauv sitl` with no human: it must recognise
the vehicle, name its mode, fetch every parameter, set a mode by name and arm. An independent
pymavlink client on the same SITL port confirms what MAVProxy did."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import threading
import time

import pytest
from test_sitl import Sitl

from firmware_bridge.companion import VehicleLink
from firmware_bridge.params import ParamStore

MAVPROXY = shutil.which("mavproxy.py", path=os.path.dirname(sys.executable)) or shutil.which("mavproxy.py")


class Console:
    """MAVProxy's interactive console on pipes."""

    def __init__(self, args, cwd):
        self.proc = subprocess.Popen(args, cwd=cwd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1)
        self.lines: list[str] = []
        self._cv = threading.Condition()
        threading.Thread(target=self._reader, daemon=True).start()

    def _reader(self):
        for line in self.proc.stdout:
            with self._cv:
                self.lines.append(line.rstrip("\n"))
                self._cv.notify_all()

    def send(self, cmd: str) -> int:
        with self._cv:
            n = len(self.lines)
        self.proc.stdin.write(cmd + "\n")
        self.proc.stdin.flush()
        return n

    def expect(self, pattern: str, since: int = 0, timeout_s: float = 30.0) -> re.Match:
        rx = re.compile(pattern)
        end = time.monotonic() + timeout_s
        with self._cv:
            while True:
                for line in self.lines[since:]:
                    m = rx.search(line)
                    if m:
                        return m
                left = end - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"MAVProxy never printed /{pattern}/; output:\n" + "\n".join(self.lines))
                self._cv.wait(left)

    def close(self):
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()
            except OSError:
                pass
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()


@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed (pip install MAVProxy)")
def test_mavproxy_heartbeat_params_mode_arm(tmp_path):
    sitl = Sitl(speedup="2")
    con = None
    try:
        con = Console([MAVPROXY, f"--master=udpout:127.0.0.1:{sitl.port}", "--no-state",
                       "--default-modules=param,mode,arm,cmdlong,misc"], cwd=tmp_path)
        con.expect(r"Detected vehicle 1:1")
        con.expect(r"^LOITER> |Mode LOITER")  # the ArduCopter mode name from custom_mode 5
        n = int(con.expect(r"Received (\d+) parameters").group(1))
        assert n == len(ParamStore()) == 53

        from controllers.gains import ControllerGains

        i = con.send("param show CTL_A_POS_P_Z")
        kz = ControllerGains().air.position_gain_npm[2]
        assert float(con.expect(r"CTL_A_POS_P_Z\s+([-\d.]+)", i).group(1)) == pytest.approx(kz, abs=1e-4)
        i = con.send("param show GUID_TIMEOUT")
        assert float(con.expect(r"GUID_TIMEOUT\s+([-\d.]+)", i).group(1)) == pytest.approx(3.0)

        i = con.send("mode GUIDED")
        con.expect(r"COMMAND_ACK: DO_SET_MODE: ACCEPTED", i)
        con.expect(r"Mode GUIDED", i)
        i = con.send("arm throttle")
        con.expect(r"COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", i)
        con.expect(r"^ARMED|ARMED$", i)

        con.send("param set CTL_A_VEL_P_Z 5.2")  # MAVProxy queues it; read back until applied
        for _ in range(20):
            i = con.send("param fetch CTL_A_VEL_P_Z")
            value = float(con.expect(r"CTL_A_VEL_P_Z = ([-\d.]+)", i).group(1))
            if value == pytest.approx(5.2):
                break
            time.sleep(0.5)
        assert value == pytest.approx(5.2)
        i = con.send("param set CTL_A_TILT_MAX 500")  # above its max (89 deg): refused
        con.expect(r"CTL_A_TILT_MAX: 500 outside \[1, 89\] deg", i)

        # an independent client on the same port sees what MAVProxy did
        v = VehicleLink(f"udpout:127.0.0.1:{sitl.port}", source_system=254, source_component=190)
        try:
            v.wait_heartbeat(10.0)
            v.wait_for(lambda: v.heartbeat.custom_mode == 4 and v.armed, 10.0, "GUIDED and armed")
            assert v.param_get("CTL_A_VEL_P_Z") == pytest.approx(5.2)
            assert v.param_get("CTL_A_TILT_MAX") == pytest.approx(ControllerGains().air.max_tilt_deg)
        finally:
            v.close()

        i = con.send("mode LOITER")
        con.expect(r"Mode LOITER", i)
    finally:
        if con is not None:
            con.close()
        err = sitl.close()
    assert "Traceback" not in err

