"""The EKF's one model: the committed generated code is what the CasADi model prints, every
generated function agrees with CasADi itself and with finite differences, and the run-time
package imports neither casadi nor mujoco nor torch."""

from __future__ import annotations

import math
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from huauv_stack.companion.ekf import _generated as gen
from huauv_stack.companion.ekf import model

FUNS = {f.name(): f for f, _ in model.functions()}


def _rand_quat(rng):
    q = rng.standard_normal(4)
    return q / np.linalg.norm(q)


def test_generated_file_is_fresh():
    assert model.GENERATED_PATH.read_text() == model.generate(), (
        "huauv_stack/companion/ekf/_generated.py is stale: run python -m huauv_stack.companion.ekf.model"
    )


@pytest.mark.parametrize("seed", range(5))
def test_process_matches_casadi(seed):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(9)
    f_b = rng.standard_normal(3) * 5 + np.array([0, 0, 9.81])
    q = _rand_quat(rng)
    dt = float(rng.uniform(1e-3, 0.2))
    ref = FUNS["process"](x, f_b, q, dt, 9.81)
    got = gen.process(x, f_b, q, dt, 9.81)
    for r, g in zip(ref, got, strict=True):
        np.testing.assert_allclose(g, np.array(r).reshape(g.shape), rtol=1e-12, atol=1e-12)



def test_filter_process_is_the_generated_process_bit_for_bit():
    """filter.process (the hand-written fast form the filter runs) == gen.process, every output
    byte for byte (signed zeros included), over random states, forces, attitudes (identity and
    its negative among them) and intervals; and the filter's measurement Jacobians are the
    generated ones."""
    from huauv_stack.companion.ekf import filter as ekf_filter

    rng = np.random.default_rng(11)
    for i in range(5000):
        x = rng.standard_normal(9) * rng.choice([1e-3, 1.0, 1e3])
        f_b = rng.standard_normal(3) * 5 + np.array([0, 0, 9.81])
        q = _rand_quat(rng) if i % 5 else np.array([1.0, 0.0, 0.0, 0.0]) * rng.choice([1.0, -1.0])
        dt = float(rng.choice([0.01, 0.02, rng.uniform(1e-4, 0.5)]))
        ref = gen.process(x, f_b, q, dt, 9.81)
        got = ekf_filter.process(x, f_b, q, dt, 9.81)
        for r, g in zip(ref, got, strict=True):
            assert g.shape == r.shape and g.tobytes() == r.tobytes(), i
    x = rng.standard_normal(9)
    assert ekf_filter._H_POSITION.tobytes() == gen.meas_position(x)[1].tobytes()
    assert ekf_filter._H_DEPTH.tobytes() == gen.meas_depth(x, 0.3)[1].tobytes()
    assert ekf_filter._H_BARO.tobytes() == gen.meas_baro(x, 0.3)[1].tobytes()

def test_process_jacobian_matches_finite_differences():
    rng = np.random.default_rng(7)
    x = rng.standard_normal(9)
    f_b = np.array([0.3, -0.2, 9.9])
    q = _rand_quat(rng)
    dt = 0.01
    x1, F, _ = gen.process(x, f_b, q, dt, 9.81)
    eps = 1e-6
    for i in range(9):
        dx = np.zeros(9)
        dx[i] = eps
        num = (gen.process(x + dx, f_b, q, dt, 9.81)[0] - gen.process(x - dx, f_b, q, dt, 9.81)[0])
        np.testing.assert_allclose(F[:, i], num / (2 * eps), atol=1e-8)


def test_process_physics():
    """At rest and level the accelerometer reads +g up and nothing moves; a bias the state
    holds is subtracted; a pure +1 m/s^2 world x force integrates as p = a t^2 / 2."""
    q = np.array([1.0, 0, 0, 0])
    x1, _, _ = gen.process(np.zeros(9), [0, 0, 9.81], q, 0.5, 9.81)
    np.testing.assert_allclose(x1, 0.0, atol=1e-15)
    xb = np.r_[np.zeros(6), 0.1, 0.0, 0.0]
    x1, _, _ = gen.process(xb, [0.1, 0, 9.81], q, 0.5, 9.81)
    np.testing.assert_allclose(x1[:6], 0.0, atol=1e-15)
    # yawed 90 deg: body x is world y
    qy = np.array([math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])
    x1, _, _ = gen.process(np.zeros(9), [1.0, 0, 9.81], qy, 2.0, 9.81)
    np.testing.assert_allclose(x1[:6], [0, 2.0, 0, 0, 2.0, 0], atol=1e-12)


@pytest.mark.parametrize("name", ["meas_position", "meas_depth", "meas_baro"])
def test_measurements_match_casadi(name):
    rng = np.random.default_rng(3)
    x = rng.standard_normal(9)
    args = (x,) if name == "meas_position" else (x, 0.25)
    ref = FUNS[name](*args)
    got = getattr(gen, name)(*args)
    for r, g in zip(ref, got, strict=True):
        np.testing.assert_allclose(g, np.array(r).reshape(g.shape), rtol=1e-14)
    if name == "meas_depth":
        assert got[0][0] == pytest.approx(0.25 - x[2])
    if name == "meas_baro":
        assert got[0][0] == pytest.approx(x[2] - 0.25)


@pytest.mark.parametrize("seed", range(5))
def test_relative_matches_casadi_and_closed_form(seed):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-4, 4, 3)
    t = rng.uniform(-4, 4, 3)
    yaw = float(rng.uniform(-math.pi, math.pi))
    ref = FUNS["relative"](p, yaw, t)
    z, J = gen.relative(p, yaw, t)
    np.testing.assert_allclose(z, np.array(ref[0]).ravel(), rtol=1e-12)
    np.testing.assert_allclose(J, np.array(ref[1]), rtol=1e-10, atol=1e-12)
    d = t - p
    e = math.atan2(d[1], d[0]) - yaw
    e = (e + math.pi) % (2 * math.pi) - math.pi
    assert z[0] == pytest.approx(np.linalg.norm(d), rel=1e-12)
    assert z[1] == pytest.approx(e, abs=1e-12)
    assert -math.pi <= z[1] <= math.pi
    assert z[2] == pytest.approx(math.atan2(d[2], math.hypot(d[0], d[1])), abs=1e-12)


def test_yaw_of_quat():
    for yaw in (-3.0, -1.0, 0.0, 0.5, 2.9):
        q = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        assert gen.yaw_of_quat(q)[0] == pytest.approx(yaw, abs=1e-12)


def test_printer_refuses_unknown_operations():
    from huauv_stack.companion.ekf.codegen import function_source

    x = ca.SX.sym("x")
    with pytest.raises(NotImplementedError):
        function_source(ca.Function("f", [x], [ca.erf(x)], ["x"], ["y"]), "")


def test_runtime_imports_no_casadi_mujoco_torch():
    code = (
        "import sys\n"
        "import huauv_stack.companion.ekf, huauv_stack.benches.ekf\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('casadi', 'mujoco', 'torch')]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def _generated_filter(monkeypatch):
    """Make RelativeEkf run on the generated functions themselves (gen.process, gen.meas_*):
    the reference its fast forms must reproduce."""
    from huauv_stack.companion.ekf import filter as ekf_filter

    monkeypatch.setattr(ekf_filter, "process", gen.process)

    orig_apply = ekf_filter.RelativeEkf._apply

    def apply(self, source, t, z, h, H, R):  # h, H of gen.meas_depth / meas_baro / meas_position
        if len(z) == 1:
            fun = gen.meas_depth if source == "depth" else gen.meas_baro
            h, H = fun(self.x, self.params.water_z_m)
        elif source in ("position", "usbl"):
            h, H = gen.meas_position(self.x)
        return orig_apply(self, source, t, z, h, H, R)

    monkeypatch.setattr(ekf_filter.RelativeEkf, "_apply", apply)


@pytest.mark.parametrize("seed", [0, 3])
def test_filter_on_fast_forms_is_the_filter_on_generated_functions(seed, monkeypatch):
    """A whole synthetic air -> water -> air flight (IMU, attitude, positioning, USBL, depth,
    barometer) through RelativeEkf: with its fast process and constant Jacobians, and again on
    gen.process and gen.meas_*; every state and covariance after every message bit for bit."""
    from huauv_stack.companion.ekf.filter import RelativeEkf
    from huauv_stack.companion.ekf.params import EkfParams
    from huauv_stack.companion.ekf.synthetic import synthetic_flight

    flight = synthetic_flight(seed)

    def run():
        ekf = RelativeEkf(EkfParams.from_profile("tank", water_z_m=flight.water_z))
        out = []
        for m in flight.messages:
            ekf.process(m)
            out.append(ekf.x.tobytes() + ekf.P.tobytes())
        return out, dict(ekf.accepted), dict(ekf.rejected)

    fast, acc, rej = run()
    _generated_filter(monkeypatch)
    ref, acc_ref, rej_ref = run()
    assert {"imu", "position", "usbl", "depth", "baro"} <= set(acc)
    assert (acc, rej) == (acc_ref, rej_ref)
    assert fast == ref
