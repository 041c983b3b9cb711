"""`huauv sitl` as a real process, driven over loopback UDP by a real MAVLink client
(firmware_bridge.companion, the navigator's own link) and, in places, by bare pymavlink.

Every test starts its own SITL, at --speedup so that vehicle time runs faster than the wall.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from firmware_bridge.companion import MAV_FRAME_BODY_NED, VehicleLink
from firmware_bridge.link import free_udp_port

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))



class Sitl:
    """A `huauv sitl` subprocess and a VehicleLink to it."""

    def __init__(self, *extra: str, speedup: str = "4", task: str = "air-water", lockstep: bool = True):
        self.port = free_udp_port()
        cmd = [sys.executable, "-m", "huauv_stack.cli", "sitl", "--mavlink", f"udpin:127.0.0.1:{self.port}",
               "--speedup", speedup, "--task", task, *extra]
        self.proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.v = VehicleLink(f"udpout:127.0.0.1:{self.port}", source_system=255, source_component=190)
        self.pos: list[tuple[float, float, float, float, float, float, float]] = []
        self.v.on_message = self._record
        try:
            self.v.wait_heartbeat(60.0)
            if lockstep and speedup != "1":  # this client stamps its setpoints (lockstep.py)
                assert self.v.enable_lockstep() == 0
        except Exception:
            self.close()
            raise

    def _record(self, m) -> None:
        if m.get_type() == "LOCAL_POSITION_NED":
            self.pos.append((m.time_boot_ms * 1e-3, m.x, m.y, m.z, m.vx, m.vy, m.vz))

    def close(self) -> str:
        self.v.close()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        return self.proc.stderr.read() if self.proc.stderr else ""

    def sample_at(self, t_s: float):
        """The LOCAL_POSITION_NED sample at vehicle time t_s (nearest)."""
        arr = np.array(self.pos)
        i = int(np.argmin(np.abs(arr[:, 0] - t_s)))
        return arr[i]

    def lockstep_velocity(self, velocity_ned, duration_s: float, delay_s=None, settle_s=0.0, **kw):
        """Stream a velocity setpoint every 0.2 s of vehicle time for duration_s, stamped with
        the LOCAL_POSITION_NED time it answers; (first, last) setpoint vehicle times."""
        v = self.v
        self.wait_vehicle_time(v.vehicle_time_s)  # fresh sample
        end = time.monotonic() + settle_s
        while time.monotonic() < end:
            v.poll(0.02)
        t0 = next_t = self.pos[-1][0]
        last = t0
        while next_t <= t0 + duration_s + 1e-6:
            self.wait_vehicle_time(next_t, 30.0)
            if delay_s is not None:
                time.sleep(delay_s())
            stamp = self.pos[-1][0]
            v.send_velocity(velocity_ned, stamp_s=stamp, **kw)
            last = stamp
            next_t = stamp + 0.2
        return t0, last

    def wait_vehicle_time(self, t_s: float, timeout_s: float = 60.0) -> None:
        self.v.wait_for(lambda: bool(self.pos) and self.pos[-1][0] >= t_s - 1e-6, timeout_s, f"vehicle time {t_s}")


@pytest.fixture
def sitl():
    s = Sitl()
    yield s
    s.close()


def test_heartbeat_identity_and_spawn_hold(sitl):
    v = sitl.v
    hb = v.heartbeat
    assert (hb.type, hb.autopilot) == (2, 3)  # MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.custom_mode == 5 and not v.armed  # boots in LOITER, disarmed
    assert hb.system_status == 3  # MAV_STATE_STANDBY
    t_end = v.vehicle_time_s + 2.0
    sitl.wait_vehicle_time(t_end)
    arr = np.array([p for p in sitl.pos if p[0] >= t_end - 2.0])
    # held at the air-water start (0, 0, 2.5) ENU = NED (0, 0, -2.5), exactly, until armed
    assert np.abs(arr[:, 1:4] - [0.0, 0.0, -2.5]).max() < 1e-9
    assert np.abs(arr[:, 4:7]).max() < 1e-9


def test_streams_rates_in_vehicle_time(sitl):
    v = sitl.v
    seen: dict[str, list[float]] = {}

    def rec(m):
        sitl._record(m)
        tb = getattr(m, "time_boot_ms", None)
        tu = getattr(m, "time_usec", None)
        t = tb * 1e-3 if tb is not None else tu * 1e-6 if tu is not None else v.vehicle_time_s
        seen.setdefault(m.get_type(), []).append(t)

    v.on_message = rec
    t0 = v.vehicle_time_s
    sitl.wait_vehicle_time(t0 + 4.0)

    def rate(name):
        ts = [t for t in seen.get(name, []) if t0 + 0.5 <= t <= t0 + 3.5]
        return len(ts) / 3.0

    assert rate("ATTITUDE") == pytest.approx(50, abs=1.5)
    assert rate("LOCAL_POSITION_NED") == pytest.approx(50, abs=1.5)
    assert rate("HIGHRES_IMU") == pytest.approx(50, abs=1.5)
    assert rate("SCALED_PRESSURE") == pytest.approx(50, abs=1.5)  # baro, in air
    assert rate("GPS_RAW_INT") == pytest.approx(10, abs=0.5)  # tank positioning, 10 Hz
    assert rate("OBSTACLE_DISTANCE") == pytest.approx(5, abs=0.5)
    assert rate("DISTANCE_SENSOR") == pytest.approx(5, abs=0.5)
    assert "SCALED_PRESSURE2" not in seen  # no depth reading in air
    od = v.last["OBSTACLE_DISTANCE"]
    assert od.sensor_type == 0 and od.frame == 12  # LASER (the LIDAR in air), BODY_FRD
    assert od.angle_offset == pytest.approx(-128.25) and od.increment_f == pytest.approx(13.5)
    assert all(0 <= d <= 1001 for d in od.distances[:20]) and all(d == 65535 for d in od.distances[20:])

    # SET_MESSAGE_INTERVAL: ATTITUDE to 10 Hz, then off, then back to the default
    assert v.set_message_interval(30, 10.0) == 0
    seen.clear()
    t1 = v.vehicle_time_s
    sitl.wait_vehicle_time(t1 + 3.2)
    n = len([t for t in seen.get("ATTITUDE", []) if t1 + 0.1 < t <= t1 + 3.1])
    assert n == pytest.approx(30, abs=1)
    assert v.command(510, 30) == 0  # GET_MESSAGE_INTERVAL -> MESSAGE_INTERVAL
    v.wait_for(lambda: "MESSAGE_INTERVAL" in v.last, 5.0)
    assert v.last["MESSAGE_INTERVAL"].interval_us == 100000
    assert v.set_message_interval(30, -1) == 0
    seen.clear()
    t2 = v.vehicle_time_s
    sitl.wait_vehicle_time(t2 + 1.0)
    assert not [t for t in seen.get("ATTITUDE", []) if t > t2 + 0.05]
    assert v.set_message_interval(30, 0) == 0  # default again
    assert v.set_message_interval(9999, 10) == 3  # not a stream: MAV_RESULT_UNSUPPORTED
    assert v.request_message(148) == 0  # AUTOPILOT_VERSION
    v.wait_for(lambda: "AUTOPILOT_VERSION" in v.last, 5.0)
    assert v.last["AUTOPILOT_VERSION"].capabilities & 8192  # MAVLINK2


def test_descend_1m_then_failsafe_then_disarm(sitl):
    """The issue's flight: GUIDED, vz = +0.25 m/s NED for 4 s -> about 1 m down; no setpoints
    for 3 s -> stop and hold; disarm (refused airborne unless forced)."""
    v = sitl.v
    assert v.set_mode("GUIDED") == 0
    assert v.custom_mode == 4 or (v.poll(0.1), True)
    assert v.arm() == 0
    v.wait_for(lambda: v.armed and v.custom_mode == 4, 5.0, "armed in GUIDED")
    t0, t_last = sitl.lockstep_velocity((0.0, 0.0, 0.25), 4.0)
    z0 = sitl.sample_at(t0)[3]
    z4 = sitl.sample_at(t0 + 4.0)[3]
    # no more setpoints: ArduPilot semantics keep the last velocity for the 3 s timeout
    sitl.wait_vehicle_time(t_last + 8.0)
    descent_4s = z4 - z0
    # about 1 m: 0.25 m/s x 4 s less the lag of the controller's velocity reference model (0.5 s)
    from controllers.gains import ControllerGains

    tau = ControllerGains().air.velocity_tau_s
    assert descent_4s == pytest.approx(0.25 * (4.0 - tau), abs=0.03)
    vz_coast = [p[6] for p in sitl.pos if t_last + 0.5 <= p[0] <= t_last + 2.9]
    assert np.mean(vz_coast) == pytest.approx(0.25, abs=0.02)
    fs = [(t, txt) for t, sev, txt in v.statustexts if txt.startswith("GUIDED: no setpoint")]
    assert fs, list(v.statustexts)
    t_fs = fs[0][0]
    assert t_last + 3.0 - 0.05 <= t_fs <= t_last + 3.0 + 0.1  # the 3 s failsafe, within a tick or two
    hold = np.array([p for p in sitl.pos if t_last + 6.0 <= p[0] <= t_last + 8.0])
    assert np.abs(hold[:, 6]).max() < 0.03  # stopped
    assert np.ptp(hold[:, 3]) < 0.03  # and holding
    total = hold[-1, 3] - z0
    assert total == pytest.approx(0.25 * (4.0 + 3.0), abs=0.03)  # 4 s + the 3 s to the failsafe

    assert v.disarm() == 2  # MAV_RESULT_DENIED: airborne
    assert v.armed
    td = v.vehicle_time_s
    assert v.disarm(force=True) == 0
    v.wait_for(lambda: not v.armed, 5.0, "disarmed")
    z_d = sitl.sample_at(td)[3]
    sitl.wait_vehicle_time(td + 0.5)
    fall = [p[3] - z_d for p in sitl.pos if td <= p[0] <= td + 0.5]
    assert max(fall) > 0.25  # rotors off: it falls (toward the water, 0.75 m below)
    print(f"descent in 4 s {descent_4s:.3f} m, after the failsafe {total:.3f} m, failsafe at +{t_fs - t_last:.2f} s")


def test_modes_commands_and_acks(sitl):
    v = sitl.v
    mav = v.mav

    def set_mode_msg(custom):
        v.acks.clear()
        mav.set_mode_send(1, 1, custom)
        v.wait_for(lambda: any(a.command == 176 for a in v.acks), 5.0, "SET_MODE ack")
        return [a for a in v.acks if a.command == 176][0].result

    assert set_mode_msg(4) == 0
    v.wait_for(lambda: v.custom_mode == 4, 5.0)
    assert set_mode_msg(5) == 0
    v.wait_for(lambda: v.custom_mode == 5, 5.0)
    assert set_mode_msg(6 << 16) == 0  # PX4 OFFBOARD -> GUIDED
    v.wait_for(lambda: v.custom_mode == 4, 5.0)
    assert set_mode_msg(99) == 2  # unknown mode: DENIED, unchanged
    assert v.command(176, 1, 17) == 0  # BRAKE: a hold synonym, reported as set
    v.wait_for(lambda: v.custom_mode == 17, 5.0)
    # DO_SET_MODE param2 6 is ArduCopter RTL (what MAVSDK's return_to_launch sends), never
    # PX4 OFFBOARD: the vehicle announces ArduPilot
    assert v.command(176, 1, 6, 0) == 0
    v.wait_for(lambda: v.custom_mode == 6, 5.0)
    assert v.command(176, 1, 3) == 2  # ArduCopter AUTO: not flown here, DENIED (never read as another)
    assert v.command(176, 1, 0) == 2  # STABILIZE: DENIED
    assert v.custom_mode == 6 or (v.poll(0.2), v.custom_mode == 6)[1]
    assert v.command(176, 1, 9) == 0  # LAND
    v.wait_for(lambda: v.custom_mode == 9, 5.0)
    assert v.command(400, 1) == 4  # arming in LAND: MAV_RESULT_FAILED ("PreArm: mode LAND not armable")
    assert v.command(176, 1, 16) == 0  # POSHOLD: hold
    v.wait_for(lambda: v.custom_mode == 16, 5.0)
    assert v.command(176, 1, 4, 3) == 0  # PX4 AUTO.LOITER (main 4, sub 3): hold
    v.wait_for(lambda: v.custom_mode == 5, 5.0)
    assert v.command(176, 1, 4, 5) == 0  # PX4 AUTO.RTL (main 4, sub 5)
    v.wait_for(lambda: v.custom_mode == 6, 5.0)
    assert v.command(176, 1, 4, 9) == 2  # a PX4 sub mode that does not exist: DENIED
    assert set_mode_msg(6 << 16) == 0  # PX4 OFFBOARD as main_mode << 16: unambiguous, GUIDED
    v.wait_for(lambda: v.custom_mode == 4, 5.0)
    assert set_mode_msg(3) == 2  # SET_MODE with ArduCopter AUTO: DENIED
    assert set_mode_msg(5) == 0
    v.wait_for(lambda: v.custom_mode == 5, 5.0)
    assert v.command(176, 0, 4) == 2  # no custom-mode flag: DENIED
    assert v.command(176, float("nan"), 4) == 2
    assert v.command(31000) == 3  # unknown command: UNSUPPORTED, but acknowledged
    assert v.command(22, 0, 0, 0, 0, 0, 0, 2.0) == 4  # NAV_TAKEOFF disarmed: FAILED
    assert v.command(400, 0.5) == 2  # arm with a nonsense param1
    assert not v.armed
    # COMMAND_INT is acknowledged too
    v.acks.clear()
    mav.command_int_send(1, 1, 1, 176, 0, 0, 1, 4, 0, 0, 0, 0, 0)
    v.wait_for(lambda: any(a.command == 176 for a in v.acks), 5.0, "COMMAND_INT ack")
    v.wait_for(lambda: v.custom_mode == 4, 5.0)
    # commands for another system are not ours: no ACK, no effect
    v.acks.clear()
    mav.command_long_send(7, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    v.poll(0.3)
    t_end = time.monotonic() + 0.5
    while time.monotonic() < t_end:
        v.poll(0.05)
    assert not any(a.command == 400 for a in v.acks) and not v.armed


def test_parameters_with_bounds(sitl):
    from controllers.gains import ControllerGains

    g = ControllerGains()
    v = sitl.v
    params = v.fetch_params(20.0)
    assert len(params) == v.param_count >= 45
    # the controller's gains, as controllers.gains defines them (float32 on the wire)
    assert params["CTL_A_POS_P_Z"] == pytest.approx(g.air.position_gain_npm[2])
    assert params["CTL_A_VEL_P_X"] == pytest.approx(g.air.velocity_gain_nspm[0])
    assert params["CTL_W_ATT_P_Y"] == pytest.approx(g.water.attitude_gain_nmprad[1])
    assert params["CTL_MED_EXIT"] == pytest.approx(g.water_exit_fraction)
    assert params["GUID_TIMEOUT"] == pytest.approx(3.0)
    x0 = params["CTL_A_POS_P_X"]
    h0 = v.param_get("_HASH_CHECK")
    assert v.param_set("CTL_A_POS_P_X", x0 + 1.0) == pytest.approx(x0 + 1.0)
    assert v.param_get("CTL_A_POS_P_X") == pytest.approx(x0 + 1.0)
    h1 = v.param_get("_HASH_CHECK")
    assert h1 != h0
    tilt = params["CTL_A_TILT_MAX"]
    assert v.param_set("CTL_A_TILT_MAX", 120.0) == pytest.approx(tilt)  # above max 89: refused
    assert v.param_set("CTL_A_POS_P_X", float("nan")) == pytest.approx(x0 + 1.0)  # not finite: refused
    enter = params["CTL_MED_ENTER"]
    assert v.param_set("CTL_MED_EXIT", enter + 0.05) == pytest.approx(params["CTL_MED_EXIT"])  # exit < enter
    assert v.param_set("GUID_TIMEOUT", 0.01) == pytest.approx(3.0)  # below min 0.1
    assert v.param_get("_HASH_CHECK") == h1  # refusals changed nothing
    assert v.param_set("CTL_A_POS_P_X", x0) == pytest.approx(x0)
    assert v.param_get("_HASH_CHECK") == h0  # back to the defaults, same hash
    assert any("outside" in txt for _, _, txt in v.statustexts)


def test_setpoint_frames_masks_and_rejections(sitl):
    v = sitl.v
    assert v.set_mode("GUIDED") == 0 and v.arm() == 0
    v.wait_for(lambda: v.armed, 5.0)
    # body frame (heading-aligned): forward 0.25 m/s. The vehicle faces +x ENU = east, so
    # LOCAL_POSITION_NED shows vy (east) = +0.25
    t0, t1 = sitl.lockstep_velocity((0.25, 0.0, 0.0), 3.0, frame=MAV_FRAME_BODY_NED)
    s = sitl.sample_at(t1)
    assert s[5] == pytest.approx(0.25, abs=0.03) and abs(s[4]) < 0.03 and abs(s[6]) < 0.03
    # yaw rate +0.5 rad/s (NED: clockwise) -> ATTITUDE yaw grows from pi/2 (east)
    yaw0 = v.last["ATTITUDE"].yaw
    t0, t1 = sitl.lockstep_velocity((0.0, 0.0, 0.0), 2.0, yaw_rate=0.5)
    dyaw = math.remainder(v.last["ATTITUDE"].yaw - yaw0, math.tau)
    assert dyaw == pytest.approx(0.5 * 2.0, abs=0.25)
    # rejected: partial velocity mask, NaN, acceleration, unknown frame; counted in SYS_STATUS
    v.request_message(1)
    v.wait_for(lambda: "SYS_STATUS" in v.last, 5.0)
    rejected0 = v.last["SYS_STATUS"].errors_count2
    mav = v.mav
    mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x0DCF, 0, 0, 0, 0.1, 0, 0, 0, 0, 0, 0, 0)  # vx ignored
    mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x05C7, 0, 0, 0, float("nan"), 0, 0, 0, 0, 0, 0, 0)
    mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x0C07, 0, 0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0)  # accel
    mav.set_position_target_local_ned_send(0, 1, 1, 33, 0x05C7, 0, 0, 0, 0.1, 0, 0, 0, 0, 0, 0, 0)  # frame 33
    mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x05C7, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, float("inf"))
    v.wait_for(lambda: v.request_message(1) == 0 and v.last["SYS_STATUS"].errors_count2 >= rejected0 + 5, 5.0,
               "5 more rejections")
    # a fast setpoint is clamped to GUID_SPD_Z (0.5 m/s), never passed on
    t0, t1 = sitl.lockstep_velocity((0.0, 0.0, -5.0), 2.0)
    assert sitl.sample_at(t1)[6] == pytest.approx(-0.5, abs=0.05)
    # a position target (LOCAL_NED, 0x0DF8): 0.5 m north of where it is, reached in a few s
    p = sitl.pos[-1]
    mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x0DF8, p[1] + 0.5, p[2], p[3], 0, 0, 0, 0, 0, 0, 0, 0)
    t = v.vehicle_time_s
    sitl.wait_vehicle_time(t + 12.0)
    q = sitl.pos[-1]
    assert q[1] - p[1] == pytest.approx(0.5, abs=0.05)
    assert abs(q[2] - p[2]) < 0.05


def test_lockstep_result_independent_of_companion_delay():
    """Lockstep: the same flight with a prompt companion and with one that answers late by a
    random 0-60 ms each step (as on a loaded machine) is the same flight. GUIDED, then arm:
    the sim waits at the spawn pose for the first stamped setpoint."""
    traces = []
    for delayed in (False, True):
        s = Sitl(speedup="max")
        try:
            v = s.v
            assert v.set_mode("GUIDED") == 0 and v.arm() == 0
            v.wait_for(lambda v=v: v.armed, 5.0)
            rng = np.random.default_rng(1)
            delay = (lambda rng=rng: float(rng.uniform(0.0, 0.06))) if delayed else None
            t0, t1 = s.lockstep_velocity((0.2, 0.1, 0.15), 6.0, delay_s=delay, settle_s=0.3, yaw_rate=0.2)
            arr = np.array([p for p in s.pos if t0 <= p[0] <= t1])
            arr[:, 0] -= t0
            traces.append(arr)
        finally:
            s.close()
    a, b = traces
    # the 50 Hz stream runs on the vehicle's own tick grid; compare at the instants both have
    ka = {int(round(t * 100)): i for i, t in enumerate(a[:, 0])}
    kb = {int(round(t * 100)): i for i, t in enumerate(b[:, 0])}
    common = sorted(set(ka) & set(kb))
    assert len(common) >= 31 and common[-1] >= 600  # at least every step instant, 0 to 6 s
    ia, ib = [ka[k] for k in common], [kb[k] for k in common]
    assert np.abs(a[ia, 1:7] - b[ib, 1:7]).max() < 1e-9  # bit for bit, up to float32 on the wire
    n = len(a)
    assert np.linalg.norm(a[n - 1, 1:4] - a[0, 1:4]) > 1.0  # and it did fly


def test_bad_arguments_are_one_line_errors():
    r = subprocess.run([sys.executable, "-m", "huauv_stack.cli", "sitl", "--speedup", "fast"], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "--speedup" in r.stderr
    r = subprocess.run([sys.executable, "-m", "huauv_stack.cli", "sitl", "--mavlink", "udpin:nonsense"], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "MAVLink URL" in r.stderr


def test_attitude_encoder_matches_the_matrix_form_bit_for_bit():
    """frames.attitude_ned (the 50 Hz ATTITUDE encoder, written out per entry) equals the matrix
    composition it replaces, signed zeros included, on random and on axis-aligned quaternions."""
    import itertools
    import struct

    from firmware_bridge import frames

    rng = np.random.default_rng(7)
    quats = list(rng.standard_normal((20000, 4)))
    vals = (0.0, -0.0, 0.5, -0.5, 1.0, -1.0, math.sqrt(0.5), -math.sqrt(0.5))
    quats += [np.array(c) for c in itertools.product(vals, repeat=4) if any(c)]
    quats += [np.array([math.cos(y / 2), 0.0, 0.0, math.sin(y / 2)]) for y in np.linspace(-math.pi, math.pi, 721)]
    differ = [q for q in quats if struct.pack("<3d", *frames.attitude_ned(q))
              != struct.pack("<3d", *frames.attitude_ned_matrix_form(q))]
    assert len(quats) > 24000 and differ == []
