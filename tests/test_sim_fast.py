"""The C kernel of sim.fast against the numpy reference path of sim.simulator.

Both paths do the same IEEE operations in the same order wherever numpy's order is known; the
exceptions (numpy's BLAS for the 3x3 rotations and the hull-grid centroid, MuJoCo's own
quaternion code is shared) leave rounding-level differences, so the trajectories agree to about
1e-14 relative and the tests hold them to 1e-9 over whole flights.
"""

import ctypes
import math
import os

import mujoco
import numpy as np
import pytest

from controllers.gains import InputLimits
from controllers.geometric import GeometricController
from controllers.types import RotorCommand, VelocitySetpoint
from sim.fast import ControllerHook
from sim.fast import loader as fast
from sim.simulator import SimConfig, Simulator

pytestmark = pytest.mark.skipif(
    fast.load_library() is None, reason="fast kernel not built (python -m sim.fast.build)"
)

RTOL = 1e-9


def pair(scn, seed=4, **kw):
    return (
        Simulator(scn, SimConfig(backend="numpy", **kw), seed=seed),
        Simulator(scn, SimConfig(backend="c", **kw), seed=seed),
    )


def snapshot(sim) -> np.ndarray:
    return np.concatenate([
        sim.d.qpos, sim.d.qvel, [sim.d.time], sim.rotor_speed_radps, sim.rotor_cmd_radps,
        sim.thrust_n, sim.buoyancy_n, [sim.submerged_fraction], sim.rotor_water,
        sim.rotation().ravel(), sim.d.xfrc_applied[sim.body_id], sim.m.dof_armature[:6],
        sim.d.ctrl, sim.wind.state,
    ])


def assert_same(a, b, rtol=RTOL):
    xa, xb = snapshot(a), snapshot(b)
    err = np.abs(xa - xb) / (1.0 + np.abs(xa))
    assert err.max() <= rtol, f"max rel err {err.max():.3g} at {int(err.argmax())}"
    assert a.tick == b.tick
    assert a.contact_seen == b.contact_seen


def mission(step: int) -> tuple[np.ndarray, float]:
    """Air at 0.6 m -> through the surface -> about 0.8 m deep -> back up and out."""
    vz = -0.25 if step < 28 else (0.0 if step < 36 else 0.25)
    return np.array([0.12, -0.05, vz]), 0.15 if step % 20 < 10 else -0.15


def fly(sims, ctrls, steps, make_hook, check=True, start=0):
    for k in range(start, start + steps):
        v, rate = mission(k)
        for sim, ctrl in zip(sims, ctrls, strict=True):
            sp = VelocitySetpoint(v, yaw_rate_radps=rate)
            sim.set_controller(make_hook(ctrl, sp, sim.dt_ctrl_s))
            sim.step(0.2)
        if check:
            assert_same(*sims)


def test_backends_are_what_was_asked(env1):
    a, b = pair(env1, nav_sensors=False)
    assert (a.backend, b.backend) == ("numpy", "c")
    os.environ["HUAUV_SIM_BACKEND"] = "numpy"
    try:
        assert Simulator(env1, SimConfig(nav_sensors=False)).backend == "numpy"
    finally:
        del os.environ["HUAUV_SIM_BACKEND"]
    assert Simulator(env1, SimConfig(nav_sensors=False)).backend == "c"
    with pytest.raises(ValueError, match="backend"):
        Simulator(env1, SimConfig(backend="gpu"))


@pytest.mark.parametrize("wind", [False, True])
def test_controlled_flight_through_the_surface_matches_numpy(env1, wind):
    """15 s: air, crossing (rotors one by one), underwater, and back out; controller in C."""
    sims = pair(env1, nav_sensors=True, wind=wind, wind_mean_mps=(0.4, -0.2, 0.0),
                current_mps=(0.05, 0.02, 0.0))
    for s in sims:
        s.reset((0.5, 0.0, 0.6), yaw_rad=0.3)
    ctrls = [GeometricController(s.p) for s in sims]
    assert ctrls[1].backend == "c"
    zs, fracs, wet = [], [], set()
    for k in range(75):
        fly(sims, ctrls, 1, ControllerHook, start=k)
        zs.append(sims[0].d.qpos[2])
        fracs.append(sims[0].submerged_fraction)
        wet.add(tuple(sims[0].rotor_water))
    assert min(zs) < -0.6 and zs[-1] > 0.1  # the mission did cross, twice
    assert 0.0 in fracs and 1.0 in fracs and any(0.0 < f < 1.0 for f in fracs)
    assert len(wet) > 2  # mixed rotor media were seen
    # the controllers end in the same state
    ca, cb = ctrls
    np.testing.assert_allclose(cb._mem, ca._mem, rtol=RTOL, atol=1e-12)
    assert ca._need_reset == cb._need_reset
    np.testing.assert_allclose(cb._last_cmd, ca._last_cmd, rtol=RTOL)
    # the navigation sensors give the same messages
    ma, mb = (s.drain_measurements() for s in sims)
    assert len(ma) == len(mb) > 1000
    for x, y in zip(ma, mb, strict=True):
        assert type(x) is type(y)
        for f in x.__dataclass_fields__:
            u, w = getattr(x, f), getattr(y, f)
            if isinstance(u, str):
                assert u == w
            else:
                np.testing.assert_allclose(w, u, rtol=1e-9, atol=1e-12)


def test_python_hook_runs_tick_by_tick_and_matches(env1):
    """A plain callable (not a ControllerHook) is called from Python each tick."""
    sims = pair(env1, nav_sensors=False)
    for s in sims:
        s.reset((0.0, 0.5, 0.3))
    ctrls = [GeometricController(s.p) for s in sims]
    seen = [[], []]

    def make(i):
        def hook_factory(ctrl, sp, dt):
            def hook(state, t):
                seen[i].append(t)
                return ctrl.update(state, sp, dt)[0]
            return hook
        return hook_factory

    for k in range(15):
        v, rate = mission(k)
        for i, (sim, ctrl) in enumerate(zip(sims, ctrls, strict=True)):
            sim.set_controller(make(i)(ctrl, VelocitySetpoint(v, yaw_rate_radps=rate), sim.dt_ctrl_s))
            sim.step(0.2)
        assert_same(*sims)
    assert seen[0] == seen[1] and len(seen[1]) == 15 * 20


def test_casadi_backend_controller_falls_back_to_python_calls(env1):
    sims = pair(env1, nav_sensors=False)
    for s in sims:
        s.reset((0.0, 0.0, 1.0))
    ctrls = [GeometricController(sims[0].p), GeometricController(sims[1].p, backend="casadi")]
    assert ControllerHook(ctrls[1], VelocitySetpoint(np.zeros(3)), 0.01).bind(sims[1].state()) is None
    fly(sims, ctrls, 5, ControllerHook, check=False)
    # casadi's VM and the generated C agree to rounding, not bit for bit
    assert_same(*sims, rtol=1e-7)


def test_refused_states_hold_the_last_command_as_in_python(env1):
    """Speed and rate limits the flight breaks: refused ticks (inside one C run, and at the
    start of a run, which goes to the Python path) hold the last command in both paths."""
    lim = InputLimits(max_speed_mps=0.3, max_angular_rate_radps=0.5)
    sims = pair(env1, nav_sensors=False)
    for s in sims:
        s.reset((0.0, 0.0, 2.0))
    ctrls = [GeometricController(s.p, limits=lim) for s in sims]
    hooks = [ControllerHook(c, VelocitySetpoint(np.zeros(3)), s.dt_ctrl_s)
             for c, s in zip(ctrls, sims, strict=True)]
    for s, h in zip(sims, hooks, strict=True):
        s.set_controller(h)
        s.step(0.2)
        s.d.qvel[3:5] = (0.45, -0.45)  # valid now; exceeds 0.5 rad/s within the step
    for _ in range(3):
        for s in sims:
            s.step(0.2)
        assert_same(*sims)
    for s in sims:
        s.d.qvel[2] = -0.6  # the first state of the next step is refused
    for _ in range(3):
        for s in sims:
            s.step(0.2)
        assert_same(*sims)
    assert hooks[0].refused_ticks == hooks[1].refused_ticks > 0
    assert hooks[0].calls == hooks[1].calls == 7 * 20
    np.testing.assert_allclose(ctrls[1]._last_cmd, ctrls[0]._last_cmd, rtol=RTOL)


@pytest.mark.parametrize("case", ["hover", "tilted_sinking", "frozen", "surface_float"])
def test_direct_rotor_commands_match(env1, case):
    sims = pair(env1, nav_sensors=True, wind=case == "hover")
    p = sims[0].p
    for s in sims:
        if case == "hover":
            s.reset((0.0, 0.0, 2.5))
            s.set_rotor_command([p.hover_rotor_speed_air_radps()] * 4)
        elif case == "tilted_sinking":
            s.reset((0.0, 0.0, -0.8), rotor_speed_radps=0.0)
            roll = math.radians(20)
            s.d.qpos[3:7] = (math.cos(roll / 2), math.sin(roll / 2), 0, 0)
            s.set_rotor_command([-20.0, 30.0, 0.0, 40.0])
        elif case == "frozen":
            s.reset((0.0, 0.0, 0.0), rotor_speed_radps=300.0)
            pitch = math.radians(15)
            s.d.qpos[3:7] = (math.cos(pitch / 2), 0, math.sin(pitch / 2), 0)
            s.freeze()
            s.set_rotor_command([1838.0, 0.0, 900.0, 40.0])
        else:
            s.reset((0.0, 0.0, -0.02), rotor_speed_radps=0.0)
    for _ in range(10):
        for s in sims:
            s.step(0.2)
        assert_same(*sims)
    if case == "frozen":
        for s in sims:
            s.freeze(False)
            s.set_rotor_command([0.0] * 4)
            s.step(0.4)
        assert_same(*sims)


def test_contact_is_seen_the_same(env1):
    """Fly into a column (2, 2, r 0.6) and sink to the floor: contacts in both paths."""
    sims = pair(env1, nav_sensors=False)
    for s in sims:
        s.reset((1.0, 1.0, -1.2))
    ctrls = [GeometricController(s.p) for s in sims]
    for _ in range(25):
        for s, c in zip(sims, ctrls, strict=True):
            s.contact_seen = False
            s.set_controller(ControllerHook(c, VelocitySetpoint(np.array([0.25, 0.25, -0.25])), s.dt_ctrl_s))
            s.step(0.2)
        assert_same(*sims)
    assert sims[1].contact_seen and sims[1].in_contact() == sims[0].in_contact()


def test_profiling_timer_callback_is_restored(env1):
    lib = ctypes.CDLL(mujoco.__file__.rsplit("/", 1)[0] + "/libmujoco.so." + mujoco.__version__)
    cb = ctypes.c_void_p.in_dll(lib, "mjcb_time").value
    sim = Simulator(env1, SimConfig(backend="c", nav_sensors=False))
    sim.step(0.2)
    assert ctypes.c_void_p.in_dll(lib, "mjcb_time").value == cb


def test_hook_is_the_controller_as_a_callable(env1):
    sim = Simulator(env1, SimConfig(backend="numpy", nav_sensors=False))
    sim.reset((0.0, 0.0, 2.0))
    c1, c2 = GeometricController(sim.p), GeometricController(sim.p)
    sp = VelocitySetpoint(np.array([0.1, 0.0, 0.0]), yaw_rate_radps=0.1)
    cmd = ControllerHook(c1, sp, 0.01)(sim.state(), 0.0)
    ref, _ = c2.update(sim.state(), sp, 0.01)
    assert isinstance(cmd, RotorCommand)
    np.testing.assert_array_equal(cmd.rotor_speed_radps, ref.rotor_speed_radps)


def test_motor_lag_at_partial_immersion_matches(env1):
    """Frozen with the hubs in the ventilation band (0 < immersion < 1): speeding up, slowing
    and reversing rotors give the same speeds and thrusts in both paths, tick by tick."""
    sims = pair(env1, nav_sensors=False)
    for s in sims:
        s.reset((0.0, 0.0, -0.03), rotor_speed_radps=40.0)
        s.freeze()
    wet = sims[0].rotor_water
    assert ((wet > 0.05) & (wet < 0.95)).all(), wet
    for cmd in ([400.0, 10.0, -30.0, 0.0], [5.0, 80.0, 30.0, -60.0]):
        for _ in range(5):
            for s in sims:
                s.set_rotor_command(cmd)
                s.step(0.01)
            assert_same(*sims, rtol=1e-12)


def _random_records(n, control_hz, rng):
    """n kernel records (fast.REC_SIZE) at control_hz: random positions with the height swept
    from air through the surface band into water, random attitudes (quaternion and its matrix)
    and random velocities and rates."""
    rec = np.zeros((n, fast.REC_SIZE))
    rec[:, 0] = np.arange(1, n + 1) / control_hz
    rec[:, 1:4] = rng.uniform(-2, 2, (n, 3))
    rec[:, 3] = np.linspace(1.5, -1.5, n)  # air, surface band, water
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    rec[:, 4:8] = q
    for i in range(n):
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q[i])
        rec[i, 8:17] = m
    rec[:, 17:23] = rng.normal(size=(n, 6))
    return rec


@pytest.mark.parametrize("control_hz", [100.0, 500.0])
def test_batch_nav_sampling_is_tick_by_tick_sampling(control_hz):
    """sim.fast.nav.sample_batch == NavSensors.sample per tick: same messages, same stream."""
    from controllers.noise import profile
    from sim.fast.nav import sample_batch
    from sim.nav_sensors import NavSensors

    n = 250
    rec = _random_records(n, control_hz, np.random.default_rng(0))
    a = NavSensors(profile("tank"), control_hz, 0.0, np.random.default_rng(7))
    b = NavSensors(profile("tank"), control_hz, 0.0, np.random.default_rng(7))
    ref = []
    for i in range(n):
        r = rec[i]
        ref += a.sample(10 + i + 1, float(r[0]), r[1:4], r[4:8], r[8:17].reshape(3, 3), r[17:20], r[20:23])
    got = sample_batch(b, rec[:120], 10) + sample_batch(b, rec[120:], 130)
    assert len(got) == len(ref) and {type(x).__name__ for x in ref} >= {
        "ImuSample", "AttitudeSample", "PositionFix", "UsblFix", "DepthReading", "BaroReading"}
    for x, y in zip(ref, got, strict=True):
        assert type(x) is type(y)
        for f in x.__dataclass_fields__:
            u, w = getattr(x, f), getattr(y, f)
            if f == "accel_mps2":  # R^T (a - g) as one einsum: rounding differs
                np.testing.assert_allclose(w, u, rtol=1e-13, atol=1e-13)
            elif isinstance(u, str):
                assert u == w
            else:
                np.testing.assert_array_equal(w, u)
    np.testing.assert_array_equal(a.gyro_bias, b.gyro_bias)
    np.testing.assert_array_equal(a.accel_bias, b.accel_bias)
    assert a.rng.standard_normal() == b.rng.standard_normal()



def _same_messages(ref, got):
    """The same messages, bit for bit and type for type (arrays, numpy scalars, floats)."""
    assert len(got) == len(ref)
    for x, y in zip(ref, got, strict=True):
        assert type(x) is type(y)
        for f in x.__dataclass_fields__:
            u, w = getattr(x, f), getattr(y, f)
            assert type(u) is type(w), (f, type(u), type(w))
            if isinstance(u, str):
                assert u == w
            else:
                assert np.asarray(u).tobytes() == np.asarray(w).tobytes(), (type(x).__name__, f, u, w)


@pytest.mark.parametrize("chunk", [1, 2, 3, 7, 20, 24, 25])
def test_batch_nav_sampling_per_tick_form_is_the_array_form(chunk):
    """sample_batch's per-tick form (short batches) == its array form, bit for bit, over random
    records through air, the surface band and water; biases and stream end in the same state."""
    from controllers.noise import profile
    from sim.fast import nav as fast_nav
    from sim.nav_sensors import NavSensors

    n = 400
    rec = _random_records(n, 100.0, np.random.default_rng(1))
    a = NavSensors(profile("tank"), 100.0, 0.0, np.random.default_rng(7))
    b = NavSensors(profile("tank"), 100.0, 0.0, np.random.default_rng(7))
    ref, got = [], []
    for s in range(0, n, chunk):
        ref += fast_nav.sample_batch_arrays(a, rec[s:s + chunk], 3 + s)
        got += fast_nav.sample_batch(b, rec[s:s + chunk], 3 + s)
    assert {type(x).__name__ for x in ref} >= {
        "ImuSample", "AttitudeSample", "PositionFix", "UsblFix", "DepthReading", "BaroReading"}
    _same_messages(ref, got)
    assert a.gyro_bias.tobytes() == b.gyro_bias.tobytes()
    assert a.accel_bias.tobytes() == b.accel_bias.tobytes()
    assert a.rng.standard_normal() == b.rng.standard_normal()


def test_two_tick_flight_measurements_do_not_depend_on_the_batch_form(env1, monkeypatch):
    """A whole air -> water -> air flight in 2-tick sim.step calls (the SITL's): the per-tick
    form of the sensor batch gives the messages the array form gives, bit for bit."""
    from sim.fast import nav as fast_nav

    def flight():
        sim = Simulator(env1, SimConfig(backend="c"), seed=5)
        sim.reset((0.0, 0.0, 0.6))
        ctrl = GeometricController(sim.p)
        out = []
        for k in range(50):
            v, rate = mission(k)
            sim.set_controller(ControllerHook(ctrl, VelocitySetpoint(v, yaw_rate_radps=rate), sim.dt_ctrl_s))
            for _ in range(10):
                sim.step(0.02)
            out += sim.drain_measurements()
        return out, snapshot(sim)

    got, end = flight()
    monkeypatch.setattr(fast_nav, "SCALAR_MAX_TICKS", 0)  # every batch through the array form
    ref, end_ref = flight()
    assert {type(x).__name__ for x in ref} >= {"ImuSample", "PositionFix", "UsblFix", "DepthReading",
                                               "BaroReading"}
    _same_messages(ref, got)
    assert end.tobytes() == end_ref.tobytes()

@pytest.mark.parametrize("scn_name", ["env1", "env2"])
def test_obs_ranges_match_the_numpy_sensors(scn_name, request):
    """The 20 observation ranges by C == RangeSensors + reduce_to_obs, over random poses in
    air, in the surface band (dropouts) and underwater; the random stream stays in step."""
    scn = request.getfixturevalue(scn_name)
    sims = pair(scn, seed=11, nav_sensors=False)
    rng = np.random.default_rng(3)
    kinds = set()
    close = 0
    for i in range(300):
        pos = (rng.uniform(-4.5, 4.5), rng.uniform(-4.5, 4.5),
               rng.uniform(-0.2, 0.2) if i % 3 == 0 else rng.uniform(-1.4, 3.0))
        ax = rng.normal(size=3)
        ang = rng.uniform(0, 0.6)
        q = np.concatenate([[math.cos(ang / 2)], math.sin(ang / 2) * ax / np.linalg.norm(ax)])
        out = []
        for s in sims:
            s.reset(pos, rotor_speed_radps=0.0)
            s.d.qpos[3:7] = q
            out.append(s.obs_ranges())
        (ra, ka), (rb, kb) = out
        assert ka == kb
        kinds.add(ka)
        np.testing.assert_allclose(rb, ra, rtol=1e-12, atol=1e-12)
        close += (ra < 9.99).sum()
    assert kinds == {"lidar", "sonar"} and close > 300
    assert sims[0].rng.random() == sims[1].rng.random()


def test_set_wind_after_reset_matches(env1):
    """Wind switched on per episode (the env's way), with nav sensors drawing in between."""
    sims = pair(env1, seed=5, nav_sensors=True)
    p = sims[0].p
    for s in sims:
        s.reset((0.0, 0.0, 2.0))
        s.set_wind((0.8, -0.3, 0.0), 0.3, 2.0)
        s.set_rotor_command([p.hover_rotor_speed_air_radps()] * 4)
    for _ in range(10):
        for s in sims:
            s.step(0.2)
        assert_same(*sims)
    assert np.abs(sims[1].wind.state - sims[1].wind.mean).max() > 0.01  # it gusted
    for s in sims:  # and a new episode without wind: it blows as reset left it
        s.reset((0.0, 0.0, 2.0))
        s.step(0.2)
    assert_same(*sims)
    np.testing.assert_array_equal(sims[1].wind.state, sims[1].wind.mean)


def test_pickled_simulator_gets_its_own_kernel(env1):
    import pickle

    a = Simulator(env1, SimConfig(backend="c", nav_sensors=False), seed=2)
    a.reset((0.0, 0.0, 1.5))
    a.step(0.2)
    b = pickle.loads(pickle.dumps(a))
    assert b.backend == "c" and b._fast._d_addr == b.d._address != a.d._address
    for s in (a, b):
        s.step(0.4)
    np.testing.assert_array_equal(a.d.qpos, b.d.qpos)
    np.testing.assert_array_equal(a.obs_ranges()[0], b.obs_ranges()[0])


def test_without_the_library_auto_is_numpy_and_c_is_a_clear_error(tmp_path):
    import subprocess
    import sys

    code = (
        "from sim.scenario import load_scenario\n"
        "from sim.simulator import SimConfig, Simulator\n"
        "from sim.fast.loader import FastKernelError\n"
        "s = Simulator(load_scenario('env1'), SimConfig(nav_sensors=False))\n"
        "s.step(0.2)\n"
        "print(s.backend)\n"
        "try:\n"
        "    Simulator(load_scenario('env1'), SimConfig(backend='c'))\n"
        "except FastKernelError as e:\n"
        "    print('error:', e)\n"
    )
    env = {**os.environ, "HUAUV_SIMFAST_BUILD_DIR": str(tmp_path)}
    env.pop("HUAUV_SIM_BACKEND", None)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert out[0] == "numpy"
    assert out[1].startswith("error:") and "python -m sim.fast.build" in out[1]
