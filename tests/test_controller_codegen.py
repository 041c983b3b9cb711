"""Generated C: committed copy current, compiled library equal to the casadi.Function to 1e-9,
fallback without a compiler."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import build, codegen
from controllers import dynamics as dyn
from controllers.derivation import MEMORY_LAYOUT, SETPOINT_LAYOUT, STATE_LAYOUT
from controllers.gains import ControllerGains, gain_vector
from controllers.geometric import GeometricController
from controllers.native import CasadiKernel, CKernel, load_kernel
from controllers.params import DEFAULT_VEHICLE
from controllers.types import VehicleState, VelocitySetpoint

P = dyn.vehicle_vector(DEFAULT_VEHICLE)
G = gain_vector(ControllerGains(), DEFAULT_VEHICLE.weight_n)


def test_committed_generated_c_is_what_the_derivation_gives():
    stale = codegen.diff_committed()
    assert stale == [], f"{stale} stale: run python -m controllers.codegen and commit"


@pytest.fixture(scope="module")
def fresh_library(tmp_path_factory):
    if build.find_compiler() is None:
        pytest.skip("no C compiler on this machine")
    lib = build.build(verbose=False, build_dir=tmp_path_factory.mktemp("ctrl_build"))
    assert lib is not None and lib.exists()
    return lib


def random_step_inputs(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    x = np.concatenate([
        rng.uniform(-5, 5, 3), rng.uniform(-2, 2, 3), q, rng.uniform(-5, 5, 3),
        [rng.choice([0.0, 1.0, rng.uniform()])], rng.integers(0, 2, 4).astype(float),
    ])
    sp = np.concatenate([
        rng.uniform(-1, 1, 3), [rng.integers(0, 3)], rng.uniform(-1, 1, 1),
        rng.uniform(-math.pi, math.pi, 1), [rng.integers(0, 2)], [rng.uniform(1e-3, 0.05)],
    ])
    mem = np.concatenate([
        x[0:3] + rng.uniform(-0.6, 0.6, 3), rng.uniform(-1, 1, 3),
        rng.uniform(-math.pi, math.pi, 1), [rng.integers(0, 2)], [rng.choice([-1.0, 1.0])],
        rng.uniform(-0.1, 0.1, 3), [rng.integers(0, 2)],
    ])
    assert x.size == STATE_LAYOUT.size and sp.size == SETPOINT_LAYOUT.size
    assert mem.size == MEMORY_LAYOUT.size
    return [x, sp, mem, G, P]


def random_alloc_inputs(rng):
    return [rng.uniform(-40, 120, 1), rng.uniform(-3, 3, 3), rng.integers(0, 2, 4).astype(float),
            rng.choice([0.0, 1.0]) * rng.uniform(-1.5, 1.5, 4), P]


@pytest.mark.parametrize("name,gen", [("huauv_ctrl_step", random_step_inputs),
                                      ("huauv_allocate", random_alloc_inputs)])
def test_compiled_c_equals_casadi_function(fresh_library, name, gen):
    c, py = CKernel(name, fresh_library), CasadiKernel(name)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(300):
        inputs = gen(rng)
        for k in (c, py):
            for buf, val in zip(k.inputs, inputs, strict=True):
                buf[:] = val
            k()
        for a, b in zip(c.outputs, py.outputs, strict=True):
            assert np.isfinite(a).all() and np.isfinite(b).all()
            worst = max(worst, float(np.max(np.abs(a - b))))
    assert worst <= 1e-9, worst


def test_controller_backends_agree_over_a_trajectory(fresh_library):
    """The same state sequence through the C and casadi controllers: commands equal to 1e-9."""
    ctrl_c = GeometricController(backend="c", lib_path=fresh_library)
    ctrl_py = GeometricController(backend="casadi")
    assert (ctrl_c.backend, ctrl_py.backend) == ("c", "casadi")
    rng = np.random.default_rng(3)
    t = 0.0
    for i in range(400):
        t += 0.01
        depth = 1.0 - 0.01 * i  # a slow dive through the surface
        s = float(np.clip(0.5 - depth / 0.09, 0.0, 1.0))
        yaw = 0.3 * math.sin(t)
        tilt = 0.05 * rng.normal(size=2)
        q = np.array([math.cos(yaw / 2), tilt[0], tilt[1], math.sin(yaw / 2)])
        q /= np.linalg.norm(q)
        st = VehicleState(np.array([0.2 * t, 0.0, depth]), rng.normal(0, 0.05, 3), q,
                          rng.normal(0, 0.2, 3), s, (depth < 0.0,) * 4)
        sp = VelocitySetpoint(np.array([0.25, 0.0, -0.25]), yaw_rad=0.2)
        a, sa = ctrl_c.update(st, sp, 0.01)
        b, sb = ctrl_py.update(st, sp, 0.01)
        assert sa.valid and sb.valid
        np.testing.assert_allclose(a.rotor_speed_radps, b.rotor_speed_radps, rtol=0, atol=1e-9)
        np.testing.assert_allclose(sa.diag, sb.diag, rtol=0, atol=1e-9)


def test_without_compiler_build_says_so_and_the_casadi_path_is_used(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(build.sysconfig, "get_config_var", lambda name: None)
    assert build.find_compiler() is None
    assert build.build(verbose=False, build_dir=tmp_path / "b") is None
    k = load_kernel("huauv_ctrl_step", "auto", lib_path=tmp_path / "b" / "missing.so")
    assert k.backend == "casadi"
    ctrl = GeometricController(lib_path=tmp_path / "b" / "missing.so")
    assert ctrl.backend == "casadi"
    cmd, st = ctrl.update(
        VehicleState(np.array([0, 0, 1.0]), np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3),
                     0.0, (False,) * 4),
        VelocitySetpoint(np.zeros(3)), 0.01,
    )
    assert st.valid and st.backend == "casadi"
    np.testing.assert_allclose(cmd.rotor_speed_radps, DEFAULT_VEHICLE.hover_rotor_speed_air_radps())


def test_asking_for_c_without_the_library_is_an_error(tmp_path):
    from controllers.native import KernelError

    with pytest.raises(KernelError, match="controllers.build"):
        load_kernel("huauv_ctrl_step", "c", lib_path=tmp_path / "missing.so")
