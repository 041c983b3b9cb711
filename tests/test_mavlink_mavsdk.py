"""`huauv sitl --speedup 8` driven by MAVSDK (the `mavsdk` package, libcmavsdk 4.1), as a new
user would: Action, Telemetry, Param and Offboard plugins over loopback UDP. MAVSDK knows
nothing of lockstep and stamps its setpoints with its host clock: GUIDED must still run at the
requested speedup.

Flown: connect; position finite, home, armable; param read; arm; offboard velocity (0.25 m/s
down); link loss -> the 3 s failsafe holds; hold (BRAKE); RTL (ends at home, RTL_ALT above the
surface); takeoff (to 3 m); land (on the water surface, floating there).
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from test_sitl import ROOT

from firmware_bridge.frames import GeoOrigin
from firmware_bridge.link import free_udp_port
from firmware_bridge.params import BridgeParams

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.offboard import Offboard, VelocityNedYaw  # noqa: E402
from mavsdk.plugins.param import Param  # noqa: E402
from mavsdk.plugins.telemetry import Telemetry  # noqa: E402

SPEEDUP = 8
ORIGIN = GeoOrigin()  # the SITL's default --origin


def _enu(pos) -> np.ndarray:
    """MAVSDK Position -> world ENU (m), through the SITL's documented origin."""
    return ORIGIN.to_enu(int(round(pos.latitude_deg * 1e7)), int(round(pos.longitude_deg * 1e7)),
                         int(round(pos.absolute_altitude_m * 1e3)))


def _wait(pred, timeout_s: float, what: str):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def test_mavsdk_action_telemetry_param_offboard(tmp_path):
    port = free_udp_port()
    summary = tmp_path / "sitl.json"
    proc = subprocess.Popen([sys.executable, "-m", "huauv_stack.cli", "sitl", "--mavlink", f"udpin:127.0.0.1:{port}",
                             "--speedup", str(SPEEDUP), "--summary-json", str(summary)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    sdk = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
    figures = {}
    try:
        url = f"udpout://127.0.0.1:{port}"
        handle = sdk.add_any_connection_with_handle(url)
        system = sdk.first_autopilot(60.0)
        assert system is not None, "no autopilot discovered"
        action, tel, param, off = Action(system), Telemetry(system), Param(system), Offboard(system)
        texts: list[str] = []
        tel.subscribe_status_text(lambda st, *_: texts.append(st.text))

        # connect: GLOBAL_POSITION_INT, HOME_POSITION, SYS_STATUS pre-arm, EXTENDED_SYS_STATE
        _wait(lambda: math.isfinite(tel.position().latitude_deg) and tel.health().is_armable, 20.0,
              "a finite position and is_armable")
        p0 = _enu(tel.position())
        assert np.abs(p0 - [0.0, 0.0, 2.5]).max() < 0.02  # held at the env1 air-water spawn point
        assert tel.position().relative_altitude_m == pytest.approx(2.5, abs=0.01)  # above home = surface
        assert not tel.in_air() and not tel.armed()
        assert param.get_param_float("GUID_TIMEOUT") == pytest.approx(3.0)
        assert param.get_param_float("RTL_ALT") == pytest.approx(BridgeParams().rtl_altitude_m)

        action.arm()
        _wait(lambda: tel.armed() and tel.in_air(), 10.0, "armed and in air")

        # offboard velocity: 0.25 m/s down
        off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.25, 90.0))
        off.start()
        z_a = tel.position().relative_altitude_m
        down = []
        t_end = time.monotonic() + 0.5
        while time.monotonic() < t_end:
            down.append(tel.velocity_ned().down_m_s)
            time.sleep(0.02)
        figures["descent_m"] = z_a - tel.position().relative_altitude_m
        figures["descent_speed_mps"] = float(np.median(down[len(down) // 2:]))
        assert figures["descent_speed_mps"] == pytest.approx(0.25, abs=0.03)
        assert figures["descent_m"] > 0.3 and tel.in_air()

        # link loss: the SITL's 3 s setpoint failsafe stops and holds; setpoints resume on reconnect
        sdk.remove_connection(handle)
        time.sleep(6.0 / SPEEDUP)  # 6 s of vehicle time
        handle = sdk.add_any_connection_with_handle(url)
        _wait(lambda: "GUIDED: setpoints resumed" in texts, 10.0, "setpoints resumed after the failsafe")

        # hold (BRAKE): stops
        action.hold()
        time.sleep(4.0 / SPEEDUP)
        v = tel.velocity_ned()
        assert math.hypot(v.north_m_s, v.east_m_s, v.down_m_s) < 0.05
        # fly away from home, 2 m north, then RTL
        off.set_velocity_ned(VelocityNedYaw(0.5, 0.0, 0.0, 90.0))
        off.start()
        _wait(lambda: _enu(tel.position())[1] > 2.0, 20.0, "2 m north of home")
        off.stop()  # MAVSDK stops streaming setpoints (else GUIDED would follow them, not a takeoff)
        action.return_to_launch()
        _wait(lambda: tel.flight_mode().name == "RETURN_TO_LAUNCH", 5.0, "RTL reported")
        rtl_alt = BridgeParams().rtl_altitude_m

        def at_home():
            p = _enu(tel.position())
            return math.hypot(p[0], p[1]) < 0.1 and abs(p[2] - rtl_alt) < 0.1 and \
                math.hypot(tel.velocity_ned().north_m_s, tel.velocity_ned().east_m_s) < 0.05
        _wait(at_home, 40.0, "RTL at home")
        p = _enu(tel.position())
        figures["rtl_end_home_dist_m"] = math.hypot(p[0], p[1])
        figures["rtl_end_alt_m"] = float(p[2])

        # takeoff to 3 m above home
        action.set_takeoff_altitude(3.0)
        action.takeoff()
        _wait(lambda: abs(tel.position().relative_altitude_m - 3.0) < 0.05, 30.0, "takeoff altitude")
        time.sleep(2.0 / SPEEDUP)
        figures["takeoff_alt_m"] = tel.position().relative_altitude_m
        assert tel.in_air()

        # land: down to the water; there a positively buoyant vehicle disarms and floats, one
        # trimmed heavy holds its hull at the waterline (controllers.params net buoyancy)
        action.land()
        _wait(lambda: not tel.in_air(), 60.0, "landed on the water after LAND")
        from controllers.params import VehicleParams

        floats = VehicleParams().net_buoyancy_n > 0
        _wait(lambda: tel.armed() != floats, 5.0, "disarmed if it floats, else holding")
        time.sleep(10.0 / SPEEDUP)  # settles afloat
        zs = []
        for _ in range(10):
            zs.append(tel.position().relative_altitude_m)
            time.sleep(2.0 / SPEEDUP)
        figures["land_float_alt_m"] = float(np.mean(zs))
        assert abs(figures["land_float_alt_m"]) < 0.1 and np.ptp(zs) < 0.02  # at the surface, at rest
        bat = tel.battery()
        figures["battery_used_ah"] = bat.capacity_consumed_ah
        assert 0 < bat.capacity_consumed_ah and 0 < bat.remaining_percent < 100
    finally:
        sdk.destroy()
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()
        err = proc.stderr.read()
    st = json.loads(summary.read_text())
    figures["guided_speedup"] = st["mode_speedup"]["GUIDED"]
    print("\nMAVSDK vs huauv sitl --speedup 8: " + ", ".join(f"{k} {v:.3f}" for k, v in figures.items()))
    assert "no setpoint for 3 s, hold" in err and st["failsafes"] >= 1
    assert st["handler_errors"] == 0 and "Traceback" not in err
    assert st["lockstep_waits"] == 0  # MAVSDK's host-clock time_boot_ms never held the sim back
    assert figures["guided_speedup"] >= 7.5
