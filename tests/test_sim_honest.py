"""Issue 12's checks of the physics where the task lives, on the real MuJoCo model and both
backends where it matters: added mass that acts (body frame), no energy from water entry, no
velocity reversal from drag, a surface transition without a switch, bad input refused.

    .venv/bin/python -m pytest -s tests/test_sim_honest.py   # prints every figure asserted
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from controllers.geometric import GeometricController
from controllers.params import DEFAULT_VEHICLE, GRAVITY_MPS2, MediumDrag
from controllers.rotation import yaw_of_quat
from controllers.types import VelocitySetpoint
from sim import medium
from sim.fast import ControllerHook
from sim.fast import loader as fast
from sim.scenario import load_scenario
from sim.simulator import SimConfig, Simulator

P = DEFAULT_VEHICLE
BACKENDS = ["numpy"] + (["c"] if fast.load_library() is not None else [])
NO_DRAG = MediumDrag((0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3)


def make(backend="c", params=P, **kw) -> Simulator:
    cfg = SimConfig(nav_sensors=False, sensor_noise=False, params=params,
                    backend=backend if backend in BACKENDS else "numpy", **kw)
    return Simulator(load_scenario("env1"), cfg)


def quat_axis_angle(axis, angle_rad) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.array([math.cos(angle_rad / 2), *(math.sin(angle_rad / 2) * a)])


def rot(q) -> np.ndarray:
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def rotor_wrench_body(thrust_n) -> tuple[np.ndarray, np.ndarray]:
    r = np.array(P.rotor_positions_m())
    t = np.asarray(thrust_n)
    f = np.array([0.0, 0.0, t.sum()])
    tau = np.array([(r[:, 1] * t).sum(), -(r[:, 0] * t).sum(),
                    (-np.asarray(P.rotor_spin) * P.moment_constant_m * t).sum()])
    return f, tau


# --- added mass that acts ------------------------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS)
def test_first_tick_accelerations_from_rest_underwater(backend):
    """Level and fully under, at rest, rotors held at speeds that give heave, roll, pitch and
    yaw: the first tick's mean accelerations are F/(m + m_a) and tau/(J + J_a) (5 %)."""
    sim = make(backend)
    w = np.array([40.0, 26.0, 35.0, 30.0])  # rad/s, all four deep in water
    sim.reset((0.0, 0.0, -0.8), rotor_speed_radps=0.0)
    sim.rotor_speed_radps = w.copy()
    sim.set_rotor_command(w)
    sim.step(0.01)
    dt = sim.dt_ctrl_s
    a = sim.d.qvel[0:3] / dt
    alpha = sim.d.qvel[3:6] / dt
    f_b, tau_b = rotor_wrench_body(sim.thrust_n)
    fz = f_b[2] + P.full_buoyancy_n - P.weight_n
    m_eff = P.mass_kg + P.added_mass_kg[2]
    j_eff = np.asarray(P.inertia_kgm2) + np.asarray(P.added_inertia_kgm2)
    expect_a, expect_alpha = fz / m_eff, tau_b / j_eff
    rigid_a, rigid_alpha = fz / P.mass_kg, tau_b / np.asarray(P.inertia_kgm2)
    print(f"\n[{backend}] heave {a[2]:.4f} m/s^2: F/(m+m_a) {expect_a:.4f}, F/m {rigid_a:.4f}")
    print(f"[{backend}] roll/pitch/yaw {alpha.round(4)} rad/s^2: tau/(J+J_a) "
          f"{expect_alpha.round(4)}, tau/J {rigid_alpha.round(4)}")
    assert abs(a[2] / expect_a - 1.0) < 0.05
    np.testing.assert_allclose(alpha / expect_alpha, 1.0, atol=0.05)
    assert a[2] / rigid_a < 0.5  # the added mass acts: far from the rigid-body answer
    assert (np.abs(alpha / rigid_alpha) < 0.9).all()


@pytest.mark.parametrize("backend", BACKENDS)
def test_tilted_30deg_acceleration_points_where_the_body_frame_tensor_says(backend):
    """Tilted 30 deg about a diagonal, under water, thrust on: the acceleration direction is
    R M_b^-1 R^T F within 2 deg (a world-axis tensor would point it several deg off)."""
    q = quat_axis_angle((1.0, 1.0, 0.0), math.radians(30.0))
    sim = make(backend)
    sim.reset((0.0, 0.0, -0.8), rotor_speed_radps=0.0)
    sim.d.qpos[3:7] = q
    w = np.full(4, 45.0)
    sim.rotor_speed_radps = w.copy()
    sim.set_rotor_command(w)
    sim.submerged_fraction = 0.0
    sim._update_medium(step_wind=False, conserve=False)
    sim.step(0.01)
    a = sim.d.qvel[0:3] / sim.dt_ctrl_s
    R = rot(q)
    F = R @ np.array([0.0, 0.0, sim.thrust_n.sum()]) + np.array([0.0, 0.0, P.full_buoyancy_n - P.weight_n])
    M_b = P.mass_kg + np.asarray(P.added_mass_kg)
    a_body = R @ ((R.T @ F) / M_b)
    a_world = F / M_b  # the old world-axis model, for contrast

    def ang(u, v):
        return math.degrees(math.acos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1, 1)))

    err, old = ang(a, a_body), ang(a_world, a_body)
    print(f"\n[{backend}] direction error {err:.3f} deg (a world-axis tensor: {old:.2f} deg)")
    assert err < 2.0
    assert old > 5.0  # the check can tell the two models apart


@pytest.mark.parametrize("backend", BACKENDS)
def test_passive_drop_through_the_surface_gains_no_energy(backend):
    """Motors off, dropped from 0.5 m with no drag (so only the entry can change the energy):
    kinetic (with the added mass of the submerged fraction) + gravity + buoyancy potential never
    rises; entering, the velocity drops (momentum conserved), it is not kept."""
    params = dataclasses.replace(P, air_drag=NO_DRAG, water_drag=NO_DRAG)
    sim = make(backend, params=params)
    sim.reset((0.0, 0.0, 0.5), rotor_speed_radps=0.0)
    sim.set_rotor_command(np.zeros(4))
    m, ma = P.mass_kg, P.added_mass_kg[2]
    z0 = sim.d.qpos[2]
    e, w_buoy, b_prev, z_prev, vmax = [], 0.0, 0.0, z0, 0.0
    for _ in range(60):
        sim.step(0.01)
        z, vz, s = sim.d.qpos[2], sim.d.qvel[2], sim.submerged_fraction
        b = sim.buoyancy_n[2]
        w_buoy += 0.5 * (b + b_prev) * (z - z_prev)
        b_prev, z_prev = b, z
        e.append(0.5 * (m + s * ma) * vz * vz + m * GRAVITY_MPS2 * (z - z0) - w_buoy)
        vmax = max(vmax, abs(vz))
    e = np.asarray(e)
    rise = float(np.max(np.diff(e)))
    print(f"\n[{backend}] energy: start {e[0]:.4f} J, end {e[-1]:.4f} J, largest rise per tick "
          f"{rise:.2e} J, peak speed {vmax:.3f} m/s")
    assert sim.submerged_fraction == 1.0
    assert rise < 1e-3 * 0.5 * m * vmax**2  # zero to the tick's integration error
    assert e[-1] < e[0] - 0.1 * 0.5 * m * vmax**2  # the entry took energy out


@pytest.mark.parametrize("backend", BACKENDS)
def test_motors_cut_at_4_m_no_velocity_reversal(backend):
    sim = make(backend)
    sim.reset((0.0, 0.0, 4.0), rotor_speed_radps=0.0)
    sim.set_rotor_command(np.zeros(4))
    vz, zs = [], []
    for _ in range(150):
        sim.step(0.01)
        vz.append(sim.d.qvel[2])
        zs.append(sim.d.qpos[2])
    vz, zs = np.asarray(vz), np.asarray(zs)
    entry = float(-vz.min())  # the speed at the surface, before the water takes it
    print(f"\n[{backend}] entry {entry:.2f} m/s, largest upward velocity {vz.max():.4f} m/s, "
          f"speed 0.1 s after full submersion {-vz[np.argmax(zs < -0.05) + 10]:.3f} m/s")
    assert entry > 8.0
    assert vz.max() <= 0.0  # no reversal
    assert np.all(np.diff(np.abs(vz[zs < -0.05])) <= 1e-9)  # under water it only slows


def test_implicit_drag_never_reverses_a_velocity():
    """Drag alone, for every speed in (and well past) the tank's range, on every axis: one tick
    of drag takes off less than the speed it had."""
    R = np.eye(3)
    for frac in (0.0, 0.3, 1.0):
        for v in (0.01, 0.3, 1.0, 4.0, 8.0, 20.0, 60.0):
            for k in range(3):
                vel = np.zeros(3)
                vel[k] = v
                # weightless, unbuoyant: only drag (gravity cancelled by an equal buoyancy)
                f, _ = medium.tick_wrench(
                    P, frac, R, vel, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(4),
                    np.array(P.rotor_positions_m()).T, np.array([0, 0, P.weight_n]), np.zeros(3), 0.01)
                net = f[k] - (P.weight_n if k == 2 else 0.0)  # xfrc also cancels MuJoCo's gravity
                dv = net / P.mass_kg * 0.01
                assert -v < dv < 0.0, (frac, v, k, dv)


# --- the surface transition -----------------------------------------------------------------


def test_immersion_curve_is_the_cited_one_and_continuous():
    r = P.rotor_radius_m
    depth = np.linspace(-0.2, 0.3, 5001)
    beta = medium.rotor_immersion(-depth, 0.0, r)
    assert beta[0] == 0.0 and beta[-1] == 1.0
    assert np.all(np.diff(beta) >= 0.0)  # more depth, never less thrust
    assert np.max(np.abs(np.diff(beta))) < 2e-3  # continuous: no step on a 0.1 mm grid
    at = medium.rotor_immersion(np.array([0.0, -1.3 * r, 0.477 * r]), 0.0, r)
    np.testing.assert_allclose(at, [1 - 0.675, 1.0, 0.0], atol=2e-3)


def test_thrust_is_continuous_through_the_surface():
    """Frozen, the hubs moved through the surface 1 mm per tick at a fixed rotor torque: the
    thrust changes smoothly (the prop settles at the new medium's speed for the same torque)."""
    sim = make("c")
    sim.reset((0.0, 0.0, 0.08), rotor_speed_radps=744.0)
    sim.set_rotor_command(np.full(4, 744.0))
    sim.step(0.1)
    t = []
    for _ in range(200):
        sim.d.qpos[2] -= 0.001
        sim.freeze()
        sim.step(0.01)
        t.append(sim.thrust_n.sum())
        sim.freeze(False)
        sim.set_rotor_command(sim.rotor_speed_radps)  # hold the speed the prop settled at
    t = np.asarray(t)
    jump = float(np.max(np.abs(np.diff(t))))
    print(f"\nthrust {t[0]:.2f} N -> {t[-1]:.2f} N, largest change per 1 mm tick {jump:.3f} N")
    assert jump < 0.05 * t[0]


def flight(start, setpoint_at, duration_s, backend="c", velocity=(0.0, 0.0, 0.0)):
    sim = make(backend)
    sim.reset(start, velocity_mps=velocity)
    # already flying: the rotors start at the speeds the controller asks for there
    w0, _ = GeometricController(sim.p).update(sim.state(), setpoint_at(0.0), sim.dt_ctrl_s)
    sim.reset(start, velocity_mps=velocity, rotor_speed_radps=0.0)
    sim.rotor_speed_radps = w0.rotor_speed_radps.copy()
    ctrl = GeometricController(sim.p)
    n = int(round(duration_s / 0.2))
    acc, wet, modes, z = [], [], [], []
    for k in range(n):
        sim.set_controller(ControllerHook(ctrl, setpoint_at(k * 0.2), sim.dt_ctrl_s))
        for _ in range(20):
            v0 = sim.d.qvel[0:3].copy()
            sim.step(0.01)
            acc.append((sim.d.qvel[0:3] - v0) / 0.01)
            wet.append(sim.rotor_water > 0.5)
            modes.append(ctrl._mem[7])
            z.append(sim.d.qpos[2])
    return sim, np.asarray(acc), np.asarray(wet), np.asarray(modes), np.asarray(z)


def test_holding_at_the_waterline_is_a_settled_hover():
    """Holding position with the hubs 1 cm above the water for 5 s, starting as it sinks at
    5 cm/s: at most 10 wet/dry switches (rotor flags and the controller's medium), |a_z| at most
    1 m/s^2."""
    sim, acc, wet, modes, z = flight((0.0, 0.0, 0.01), lambda t: VelocitySetpoint(np.zeros(3)), 5.0,
                                     velocity=(0.0, 0.0, -0.05))
    switches = int(np.abs(np.diff(wet.astype(int), axis=0)).sum() + np.abs(np.diff(modes)).sum())
    az = float(np.max(np.abs(acc[:, 2])))
    print(f"\nwaterline hold: {switches} switches in 5 s, max |a_z| {az:.3f} m/s^2, "
          f"z {z.min():.4f} .. {z.max():.4f} m")
    assert sim.check_warnings() == {} and not sim.contact_seen
    assert switches <= 10
    assert az <= 1.0


def test_ten_vertical_and_two_gliding_crossings_without_a_jolt():
    """Ten vertical crossings (0.4 m above to 0.4 m below, 0.25 m/s) and two gliding ones
    (0.25 m/s forward while crossing): no NaN, no contact, no acceleration above 1 g."""
    def vertical(t):  # 3.2 s down, 3.2 s up: each leg crosses once
        return VelocitySetpoint(np.array([0.0, 0.0, -0.25 if int(t // 3.2) % 2 == 0 else 0.25]))

    def gliding(t):
        return VelocitySetpoint(np.array([0.25, 0.0, -0.2 if int(t // 4.0) % 2 == 0 else 0.2]))

    worst = 0.0
    for name, start, sp, dur in (("vertical", (0.0, 0.0, 0.4), vertical, 32.0),
                                 ("gliding", (-4.0, 0.0, 0.4), gliding, 8.0)):
        sim, acc, _, _, z = flight(start, sp, dur)
        above = z > 0.0
        crossings = int(np.abs(np.diff(above.astype(int))).sum())
        a_max = float(np.max(np.linalg.norm(acc, axis=1)))
        worst = max(worst, a_max)
        print(f"\n{name}: {crossings} crossings, max |a| {a_max:.2f} m/s^2, z {z.min():.2f} .. {z.max():.2f} m")
        assert np.all(np.isfinite(sim.d.qpos)) and np.all(np.isfinite(acc))
        assert not sim.contact_seen and sim.check_warnings() == {}
        assert crossings >= (10 if name == "vertical" else 2)
    assert worst <= GRAVITY_MPS2


# --- one heading ----------------------------------------------------------------------------


def test_controller_heading_is_the_zyx_yaw_under_tilt():
    """At 0.3 rad roll and pitch the controller measures the ZYX yaw (body x axis), the one the
    env and everything else use; its old body-y heading was 0.09 rad off there."""
    from controllers.types import VehicleState

    q = quat_axis_angle((0, 0, 1), 0.7)
    for axis in ((1, 0, 0), (0, 1, 0)):
        qa = quat_axis_angle(axis, 0.3)
        w1, v1 = q[0], q[1:]
        w2, v2 = qa[0], qa[1:]
        q = np.array([w1 * w2 - v1 @ v2, *(w1 * v2 + w2 * v1 + np.cross(v1, v2))])
    st = VehicleState(np.zeros(3), np.zeros(3), q, np.zeros(3), 1.0, (True,) * 4)
    _, status = GeometricController().update(st, VelocitySetpoint(np.zeros(3)), 0.01)
    R = rot(q)
    old = math.atan2(-R[0, 1], R[1, 1])
    print(f"\nZYX yaw {yaw_of_quat(q):.5f}, controller {status.yaw_rad:.5f}, body-y heading {old:.5f}")
    assert status.yaw_rad == pytest.approx(yaw_of_quat(q), abs=1e-12)
    assert abs(old - yaw_of_quat(q)) > 0.05


def test_a_yaw_target_is_held_as_zyx_yaw_while_leaning_to_swim():
    """Under water at full forward speed (leaning about 25 deg) with an absolute yaw target of
    0.6 rad: the ZYX yaw settles on it."""
    sim = make("c")
    sim.reset((-4.0, -1.5, -0.7))
    ctrl = GeometricController(sim.p)
    sp = VelocitySetpoint(np.array([0.25 * math.cos(0.6), 0.25 * math.sin(0.6), 0.0]), yaw_rad=0.6)
    sim.set_controller(ControllerHook(ctrl, sp, sim.dt_ctrl_s))
    sim.step(8.0)
    R = sim.rotation()
    tilt = math.degrees(math.acos(R[2, 2]))
    yaw = yaw_of_quat(sim.d.qpos[3:7])
    print(f"\nswimming at {tilt:.1f} deg lean: ZYX yaw {yaw:.4f} rad for a 0.6 rad target")
    assert tilt > 15.0
    assert yaw == pytest.approx(0.6, abs=0.01)


def test_yaw_rate_limits_are_the_actions():
    from controllers.gains import ControllerGains, InputLimits
    from huauv_stack.companion.observation import MAX_YAW_STEP_RAD, STEP_S

    g = ControllerGains()
    assert g.air.max_yaw_rate_radps == g.water.max_yaw_rate_radps == MAX_YAW_STEP_RAD / STEP_S
    assert InputLimits().max_setpoint_yaw_rate_radps == MAX_YAW_STEP_RAD / STEP_S


# --- bad input ------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS)
def test_non_finite_input_is_refused_and_the_state_kept(backend):
    sim = make(backend)
    sim.reset((0.0, 0.0, 1.0))
    sim.set_rotor_command(np.full(4, 700.0))
    sim.step(0.1)
    before = (sim.d.qpos.copy(), sim.d.qvel.copy(), sim.rotor_cmd_radps.copy(), sim.rotor_speed_radps.copy())

    def unchanged():
        after = (sim.d.qpos, sim.d.qvel, sim.rotor_cmd_radps, sim.rotor_speed_radps)
        return all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))

    for bad in ([np.nan, 700, 700, 700], [np.inf] * 4, [700.0] * 3, "fast"):
        with pytest.raises(ValueError, match="rotor command"):
            sim.set_rotor_command(bad)
        assert unchanged()
    for kw, match in (({"position_m": (np.nan, 0, 1)}, "position_m"),
                      ({"velocity_mps": (0, np.inf, 0)}, "velocity_mps"),
                      ({"yaw_rad": np.nan}, "yaw_rad"),
                      ({"position_m": (0, 1)}, "position_m")):
        with pytest.raises(ValueError, match=match):
            sim.reset(**kw)
        assert unchanged()
    sim.set_controller(lambda state, t: type("C", (), {"rotor_speed_radps": np.full(4, np.nan)})())
    if backend == "numpy":
        with pytest.raises(ValueError, match="not finite"):
            sim.step(0.01)
        assert np.all(np.isfinite(sim.d.qpos))


def test_mujoco_warnings_are_logged_and_no_log_file_is_written(tmp_path: Path):
    """A NaN forced into MuJoCo's state (past the API's checks) raises MuJoCo's warning: it is
    counted and logged, and no MUJOCO_LOG.TXT appears in the working directory."""
    code = (
        "import numpy as np\n"
        "from sim.scenario import load_scenario\n"
        "from sim.simulator import MUJOCO_WARNINGS, SimConfig, Simulator\n"
        "s = Simulator(load_scenario('env1'), SimConfig(nav_sensors=False))\n"
        "s.d.qvel[0] = np.nan\n"
        "s.step(0.01)\n"
        "print(sum(MUJOCO_WARNINGS.values()), s.check_warnings())\n"
    )
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                         env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"}, timeout=120)
    print("\n" + out.stdout.strip(), "|", out.stderr.strip().splitlines()[-1] if out.stderr else "")
    assert out.returncode == 0, out.stderr
    assert int(out.stdout.split()[0]) >= 1
    assert "MuJoCo: Nan" in out.stderr  # logged (logging's last-resort handler prints warnings)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


@pytest.mark.parametrize("backend", BACKENDS)
def test_levelled_sonar_looks_ahead_while_leaning_to_swim(backend):
    """Under water facing the tank wall (x = 5 m) from 1.5 m: pitched 25 deg nose down, as when
    swimming at full speed, the 20 sonar ranges are the level ones (the head is levelled)."""
    out, origin_x = {}, {}
    for pitch_deg in (0.0, 25.0):
        sim = make(backend)
        sim.reset((3.5, 0.0, -0.75), rotor_speed_radps=0.0)
        sim.d.qpos[3:7] = quat_axis_angle((0, 1, 0), math.radians(pitch_deg))
        sim.freeze()
        sim.step(0.01)
        ranges, kind = sim.obs_ranges()
        assert kind == "sonar"
        out[pitch_deg] = ranges
        origin_x[pitch_deg] = float(sim.d.site_xpos[sim.ranges.sonar_site, 0])
    shift = origin_x[0.0] - origin_x[25.0]  # the head sits on the hull's nose, which moves back
    mid = out[0.0][8:12]
    print(f"\n[{backend}] ahead, level {mid.round(3)} m; leaning 25 deg {out[25.0][8:12].round(3)} m "
          f"(head {shift:.3f} m further back)")
    assert np.all(mid < 1.5)  # the wall is seen ahead
    np.testing.assert_allclose(out[25.0][8:12], mid + shift, atol=0.021)  # one 2 cm bin
