"""Geometric controller, open loop: feed-forward, allocation priorities, medium hysteresis, yaw
modes, input refusal, parameter validation and import purity."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

from controllers import dynamics as dyn
from controllers.gains import ControllerGains, GainSet, InputLimits
from controllers.geometric import GeometricController
from controllers.native import load_kernel
from controllers.params import DEFAULT_VEHICLE, RHO_AIR_KGPM3, RHO_WATER_KGPM3
from controllers.types import VehicleState, VelocitySetpoint

P = dyn.vehicle_vector(DEFAULT_VEHICLE)
MODEL = dyn.model_functions()
DT = 0.01


def mk_state(p=(0, 0, 1.0), v=(0, 0, 0), q=(1, 0, 0, 0), w=(0, 0, 0), s=0.0, wet=None):
    if wet is None:
        wet = (s >= 1.0,) * 4
    return VehicleState(np.asarray(p, float), np.asarray(v, float), np.asarray(q, float),
                        np.asarray(w, float), float(s), tuple(bool(b) for b in wet))


def hold():
    return VelocitySetpoint(np.zeros(3))


def model_xdot(st: VehicleState, w):
    x = np.concatenate([st.position_m, st.velocity_mps, st.quat_wxyz, st.angular_velocity_radps])
    wet = np.asarray(st.rotor_in_water, float)
    out = MODEL["state_derivative_fn"](x, w, wet, st.submerged_fraction, np.zeros(3), P)
    return np.asarray(out).ravel()


def test_hover_in_air_commands_the_hover_speed():
    cmd, st = GeometricController().update(mk_state(), hold(), DT)
    assert st.valid and st.reason == "" and st.medium == "air"
    np.testing.assert_allclose(cmd.rotor_speed_radps, DEFAULT_VEHICLE.hover_rotor_speed_air_radps(),
                               rtol=1e-12)


@pytest.mark.parametrize(
    "s,wet",
    [
        (0.0, (False,) * 4),  # air
        (0.5, (False,) * 4),  # hull half under, rotors (mid-plane) at the surface, dry
        (0.8, (True, False, True, False)),  # rotors crossing one by one
        (1.0, (True,) * 4),  # submerged: the trimmed-heavy vehicle's net weight carried
    ],
)
def test_feedforward_cancels_gravity_and_buoyancy_in_every_medium(s, wet):
    """At rest with a hold setpoint the commanded rotor speeds make the model's acceleration
    zero: gravity, buoyancy of the submerged fraction and each rotor's k_f are compensated."""
    st = mk_state(s=s, wet=wet)
    cmd, status = GeometricController().update(st, hold(), DT)
    assert status.valid
    xd = model_xdot(st, cmd.rotor_speed_radps)
    np.testing.assert_allclose(xd[3:6], 0.0, atol=1e-9)  # linear acceleration
    np.testing.assert_allclose(xd[10:13], 0.0, atol=1e-9)  # angular acceleration
    expected_thrust = DEFAULT_VEHICLE.weight_n - s * DEFAULT_VEHICLE.full_buoyancy_n
    assert status.wrench_achieved[0] == pytest.approx(expected_thrust, abs=1e-9)
    if s == 1.0:  # reversed exactly when the vehicle is buoyant
        buoyant = DEFAULT_VEHICLE.net_buoyancy_n > 0
        assert status.thrust_reversed == buoyant
        assert ((cmd.rotor_speed_radps < 0) == buoyant).all()


@pytest.mark.parametrize("s", [0.0, 1.0])
def test_drag_feedforward_is_the_model_drag_at_the_reference_velocity(s):
    v = np.array([0.25, 0.0, 0.0])
    st = mk_state(v=v, s=s)
    _, status = GeometricController().update(st, VelocitySetpoint(v), DT)
    f_med, _ = MODEL["medium_wrench_fn"](st.quat_wxyz, v, np.zeros(3), s, np.zeros(3), P)
    f_med = np.asarray(f_med).ravel()
    # No velocity error; the reference has moved v dt ahead during the step. The asked force
    # is the position feedback (P and one step of I) plus exactly minus the medium's force
    # (drag, gravity, buoyancy).
    np.testing.assert_allclose(status.velocity_error_mps, 0.0, atol=1e-15)
    np.testing.assert_allclose(status.position_error_m, -v * DT, atol=1e-15)
    g = ControllerGains().water if s > 0.5 else ControllerGains().air
    kx, ki = np.asarray(g.position_gain_npm), np.asarray(g.integral_gain_npms)
    expected = kx * v * DT + ki * v * DT * DT - f_med
    np.testing.assert_allclose(status.force_des_n, expected, atol=1e-12)


def test_attitude_error_gives_a_restoring_torque():
    roll, pitch = 0.2, -0.15
    q = np.array([math.cos(roll / 2), math.sin(roll / 2), 0, 0])
    _, st_r = GeometricController().update(mk_state(q=q), hold(), DT)
    q = np.array([math.cos(pitch / 2), 0, math.sin(pitch / 2), 0])
    _, st_p = GeometricController().update(mk_state(q=q), hold(), DT)
    g = ControllerGains().air
    # Lee: tau = -k_R e_R, e_R = sin(angle) about the axis for a pure roll or pitch error.
    assert st_r.torque_nm[0] == pytest.approx(-g.attitude_gain_nmprad[0] * math.sin(roll), rel=1e-6)
    assert st_p.torque_nm[1] == pytest.approx(-g.attitude_gain_nmprad[1] * math.sin(pitch), rel=1e-6)


def test_medium_switch_has_hysteresis():
    ctrl = GeometricController()
    seq = [(0.0, "air"), (0.5, "air"), (0.65, "water"), (0.5, "water"), (0.45, "water"),
           (0.35, "air"), (0.5, "air")]
    for s, medium in seq:
        _, st = ctrl.update(mk_state(s=s), hold(), DT)
        assert st.medium == medium, (s, medium)


def test_water_gains_are_used_in_water():
    air = GainSet()
    water = dataclasses.replace(air, attitude_gain_nmprad=(4.0, 4.6, 0.3))
    ctrl = GeometricController(gains=ControllerGains(air=air, water=water))
    roll = 0.1
    q = np.array([math.cos(roll / 2), math.sin(roll / 2), 0, 0])
    _, st_air = ctrl.update(mk_state(q=q, s=0.0), hold(), DT)
    ctrl.reset()
    _, st_wat = ctrl.update(mk_state(q=q, s=1.0), hold(), DT)
    assert st_air.torque_nm[0] == pytest.approx(-2.0 * st_air.attitude_error[0], rel=1e-9)
    # In water the buoyancy moment (centre of buoyancy above the centre of mass) is
    # compensated too: tau = -k_R e_R - tau_buoyancy.
    _, t_b = MODEL["medium_wrench_fn"](q, np.zeros(3), np.zeros(3), 1.0, np.zeros(3), P)
    t_b = float(np.asarray(t_b).ravel()[0])
    assert t_b < 0
    assert st_wat.torque_nm[0] == pytest.approx(-4.0 * st_wat.attitude_error[0] - t_b, rel=1e-9)


# --- allocation -----------------------------------------------------------------------------

ALLOC = load_kernel("huauv_allocate")


def allocate(T, tau, wet, v_axial=(0.0,) * 4):
    ins = (T, tau, np.asarray(wet, float), np.asarray(v_axial, float), P)
    for buf, val in zip(ALLOC.inputs, ins, strict=True):
        buf[:] = val
    ALLOC()
    w, f, wrench, rp, ys, tsat = (o.copy() for o in ALLOC.outputs)
    return w, f, wrench, float(rp[0]), float(ys[0]), bool(tsat[0] > 0.5)


F_MAX = DEFAULT_VEHICLE.max_thrust_per_rotor_n


def test_yaw_gives_way_before_thrust():
    T = DEFAULT_VEHICLE.weight_n
    w, f, wrench, rp, ys, tsat = allocate(T, [0.0, 0.0, 2.0], [0] * 4)
    assert wrench[0] == pytest.approx(T, rel=1e-12)  # the collective is kept
    assert not tsat and rp == 1.0
    assert 0.0 < ys < 1.0  # yaw is cut ...
    assert f.min() == pytest.approx(0.0, abs=1e-9)  # ... exactly to the rotor floor
    assert wrench[3] == pytest.approx(2.0 * ys, rel=1e-9)
    assert (w >= 0).all() and (w <= DEFAULT_VEHICLE.max_rotor_speed(RHO_AIR_KGPM3) + 1e-9).all()


def test_roll_pitch_keep_priority_over_thrust_at_full_throttle():
    T = 4 * F_MAX  # everything at the top
    w, f, wrench, rp, ys, tsat = allocate(T, [0.5, 0.0, 0.0], [0] * 4)
    assert rp == 1.0 and tsat
    assert wrench[1] == pytest.approx(0.5, rel=1e-9)
    assert f.max() == pytest.approx(F_MAX, rel=1e-12)
    assert wrench[0] < T


def test_reversed_thrust_in_water_and_floor_on_dry_rotors():
    w, f, wrench, rp, ys, tsat = allocate(-2.0, [0, 0, 0], [1] * 4)
    assert wrench[0] == pytest.approx(-2.0, rel=1e-12) and not tsat
    # 0.5 N astern from each rotor: k_f scaled by the astern ratio (the sim's propeller)
    kf_astern = DEFAULT_VEHICLE.prop_reverse_ratio * DEFAULT_VEHICLE.thrust_coeff(RHO_WATER_KGPM3)
    np.testing.assert_allclose(w, -math.sqrt(0.5 / kf_astern))
    # Two rotors still in air cannot push down: the collective is cut, roll/pitch kept at zero.
    w, f, wrench, rp, ys, tsat = allocate(-2.0, [0, 0, 0], [1, 1, 0, 0])
    assert tsat and wrench[0] > -2.0
    np.testing.assert_allclose(wrench[1:3], 0.0, atol=1e-12)
    assert (f[2:] >= 0).all()


# --- yaw ------------------------------------------------------------------------------------


def test_yaw_rate_setpoint_integrates_the_yaw_reference():
    ctrl = GeometricController()
    for _ in range(100):
        _, st = ctrl.update(mk_state(), VelocitySetpoint(np.zeros(3), yaw_rate_radps=0.3), DT)
    assert st.yaw_ref_rad == pytest.approx(0.3, abs=1e-9)
    assert st.torque_nm[2] > 0  # turning left


def test_absolute_yaw_is_approached_at_the_rate_limit_the_short_way():
    ctrl = GeometricController()
    start = -math.pi + 0.05
    q = np.array([math.cos(start / 2), 0, 0, math.sin(start / 2)])
    for _ in range(5):
        _, st = ctrl.update(mk_state(q=q), VelocitySetpoint(np.zeros(3), yaw_rad=math.pi - 0.05), DT)
    rate = ControllerGains().air.max_yaw_rate_radps
    assert math.remainder(st.yaw_ref_rad - start, math.tau) == pytest.approx(-5 * rate * DT, abs=1e-9)


def test_yaw_change_setpoint_is_relative_to_the_reference():
    ctrl = GeometricController()
    yaw0 = 0.4
    q = np.array([math.cos(yaw0 / 2), 0, 0, math.sin(yaw0 / 2)])
    ctrl.update(mk_state(q=q), hold(), DT)
    sp = ctrl.yaw_change_setpoint([0.1, 0, 0], -0.25)
    assert sp.yaw_rad == pytest.approx(yaw0 - 0.25, abs=1e-12)
    np.testing.assert_allclose(sp.velocity_mps, [0.1, 0, 0])


def test_nan_axis_holds_like_zero():
    a, _ = GeometricController().update(mk_state(v=(0.1, 0, 0)), VelocitySetpoint(np.array([np.nan, 0.2, np.nan])), DT)
    b, _ = GeometricController().update(mk_state(v=(0.1, 0, 0)), VelocitySetpoint(np.array([0.0, 0.2, 0.0])), DT)
    np.testing.assert_array_equal(a.rotor_speed_radps, b.rotor_speed_radps)


# --- refusal --------------------------------------------------------------------------------

GOOD = mk_state()
BAD_CASES = [
    (dataclasses.replace(GOOD, position_m=np.array([0, np.nan, 1.0])), hold(), DT, "state.p[1]"),
    (dataclasses.replace(GOOD, velocity_mps=np.array([0, 0, 1e3])), hold(), DT, "state.v[2]"),
    (dataclasses.replace(GOOD, quat_wxyz=np.array([0.5, 0, 0, 0])), hold(), DT, "quat_wxyz: norm"),
    (dataclasses.replace(GOOD, quat_wxyz=np.array([1, 0, 0])), hold(), DT, "shape"),
    (dataclasses.replace(GOOD, angular_velocity_radps=np.array([np.inf, 0, 0])), hold(), DT, "state.w[0]"),
    (dataclasses.replace(GOOD, submerged_fraction=1.5), hold(), DT, "state.s"),
    (dataclasses.replace(GOOD, submerged_fraction=-0.1), hold(), DT, "submerged_fraction"),
    (dataclasses.replace(GOOD, rotor_in_water=(True,)), hold(), DT, "rotor_in_water"),
    (GOOD, VelocitySetpoint(np.array([np.inf, 0, 0])), DT, "infinite"),
    (GOOD, VelocitySetpoint(np.array([5.0, 0, 0])), DT, "exceeds"),
    (GOOD, VelocitySetpoint(np.zeros(2)), DT, "shape"),
    (GOOD, VelocitySetpoint(np.zeros(3), yaw_rate_radps=50.0), DT, "yaw_rate"),
    (GOOD, VelocitySetpoint(np.zeros(3), yaw_rad=float("inf")), DT, "infinite"),
    (GOOD, hold(), 0.0, "dt_s"),
    (GOOD, hold(), float("nan"), "dt_s"),
    (GOOD, hold(), 1.0, "dt_s"),
    (None, hold(), DT, "not VehicleState"),
    (GOOD, "fast please", DT, "not VelocitySetpoint"),
    (GOOD, hold(), "0.01s", "malformed input"),
    (dataclasses.replace(GOOD, position_m="here"), hold(), DT, "malformed input"),
]


@pytest.mark.parametrize("state,sp,dt,needle", BAD_CASES)
def test_invalid_inputs_are_refused_with_a_reason(state, sp, dt, needle):
    ctrl = GeometricController()
    good_cmd, _ = ctrl.update(mk_state(v=(0.1, 0, 0)), VelocitySetpoint(np.array([0.2, 0, 0])), DT)
    cmd, st = ctrl.update(state, sp, dt)
    assert not st.valid and needle in st.reason, st.reason
    np.testing.assert_array_equal(cmd.rotor_speed_radps, good_cmd.rotor_speed_radps)
    assert np.isnan(st.thrust_n) and st.medium == "unknown"


def test_refused_update_leaves_the_memory_untouched():
    a, b = GeometricController(), GeometricController()
    sp = VelocitySetpoint(np.array([0.2, 0, -0.1]), yaw_rate_radps=0.2)
    for ctrl, glitch in ((a, True), (b, False)):
        ctrl.update(mk_state(), sp, DT)
        if glitch:
            ctrl.update(dataclasses.replace(GOOD, position_m=np.full(3, np.nan)), sp, DT)
    ca_, _ = a.update(mk_state(p=(0.01, 0, 1)), sp, DT)
    cb_, _ = b.update(mk_state(p=(0.01, 0, 1)), sp, DT)
    np.testing.assert_array_equal(ca_.rotor_speed_radps, cb_.rotor_speed_radps)


def test_first_update_refused_returns_zero_speeds():
    cmd, st = GeometricController().update(None, hold(), DT)
    assert not st.valid
    np.testing.assert_array_equal(cmd.rotor_speed_radps, np.zeros(4))


# --- parameters -----------------------------------------------------------------------------


def test_parameters_carry_units_bounds_and_validate():
    from dataclasses import fields

    for cls in (GainSet, ControllerGains, InputLimits):
        for f in fields(cls):
            if f.name in ("air", "water"):
                continue
            assert {"unit", "min", "max", "doc"} <= set(f.metadata), (cls.__name__, f.name)
    with pytest.raises(ValueError, match="max_tilt_deg"):
        GainSet(max_tilt_deg=95.0)
    with pytest.raises(ValueError, match="position_gain_npm.*2 values"):
        GainSet(position_gain_npm=(1.0, 2.0))
    with pytest.raises(ValueError, match="velocity_gain_nspm.*not finite"):
        GainSet(velocity_gain_nspm=(1.0, float("nan"), 1.0))
    with pytest.raises(ValueError, match="hysteresis"):
        ControllerGains(water_enter_fraction=0.4, water_exit_fraction=0.5)
    with pytest.raises(ValueError, match="min_dt_s"):
        InputLimits(min_dt_s=0.5, max_dt_s=0.1)


def test_authors_gains_are_the_defaults():
    g = ControllerGains().air
    assert g.position_gain_npm == (4.0, 4.0, 6.0)
    assert g.velocity_gain_nspm == (4.7, 4.7, 4.7)
    assert g.attitude_gain_nmprad == (2.0, 2.3, 0.15)
    assert g.rate_gain_nmsprad == (0.4, 0.52, 0.18)


def test_controllers_import_only_numpy_and_casadi():
    code = (
        "import sys, controllers.geometric, controllers.dynamics, controllers.derivation, "
        "controllers.codegen, controllers.build, controllers.native; "
        "bad = [m for m in ('mujoco', 'torch', 'pymavlink', 'logging', 'sim', 'huauv_stack') "
        "if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_water_gains_keep_the_air_loop_bandwidths():
    """k / (effective mass) and k / (effective inertia) are the same in both sets, so every
    loop's natural frequency is unchanged underwater (added mass and inertia included)."""
    from controllers.gains import water_gains_for

    p = DEFAULT_VEHICLE
    air = ControllerGains().air
    wat = water_gains_for(p)
    for i in range(3):
        m_air, m_wat = p.mass_kg, p.mass_kg + p.added_mass_kg[i]
        j_air, j_wat = p.inertia_kgm2[i], p.inertia_kgm2[i] + p.added_inertia_kgm2[i]
        assert wat.position_gain_npm[i] / m_wat == pytest.approx(air.position_gain_npm[i] / m_air)
        assert wat.velocity_gain_nspm[i] / m_wat == pytest.approx(air.velocity_gain_nspm[i] / m_air)
        assert wat.attitude_gain_nmprad[i] / j_wat == pytest.approx(air.attitude_gain_nmprad[i] / j_air)
        assert wat.rate_gain_nmsprad[i] / j_wat == pytest.approx(air.rate_gain_nmsprad[i] / j_air)
    heavy = dataclasses.replace(p, mass_kg=3.0)
    assert GeometricController(heavy).gains.water == water_gains_for(heavy)
