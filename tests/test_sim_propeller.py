"""The propeller model (issue 12, deliverable 5): thrust and torque with inflow (advance ratio)
in both media, the astern loss, and the motor lag scaled for the load, with the numbers printed
(`.venv/bin/python -m pytest -s tests/test_sim_propeller.py`). docs/physics.md, "Propellers"."""

import math

import numpy as np
import pytest

from controllers.params import DEFAULT_VEHICLE, RHO_AIR_KGPM3, RHO_WATER_KGPM3
from sim.fast.loader import load_library
from sim.simulator import SimConfig, Simulator

P = DEFAULT_VEHICLE
D = P.prop_diameter_m
J_T0 = P.prop_zero_thrust_advance
J_Q0 = P.prop_zero_torque_advance
# the static coefficients of the existing model, as K_T0 and K_Q0
K_T0 = P.thrust_coeff_air_nps2 * (2.0 * math.pi) ** 2 / (RHO_AIR_KGPM3 * D**4)
K_Q0 = P.moment_constant_m * K_T0 / D
WATER_Z = -1.0  # hubs 1 m deep in env1: fully wet (deeper than 1.3 radii)
AIR_Z = 2.5

BACKENDS = ["numpy"] + (["c"] if load_library() is not None else [])


def make(scn, backend, **kw):
    return Simulator(scn, SimConfig(nav_sensors=False, backend=backend, **kw))


def rho_at(z):
    return RHO_WATER_KGPM3 if z < 0 else RHO_AIR_KGPM3


def k_t(j):
    return K_T0 * (1.0 - j / J_T0)


def k_q(j):
    return K_Q0 * (1.0 - j / J_Q0)


def one_tick(sim, z, w, v_axial):
    """One tick at rotor speed w held (no lag transient), moving at v_axial along body z."""
    sim.reset((0.0, 0.0, z), velocity_mps=(0.0, 0.0, v_axial), rotor_speed_radps=w)
    sim.set_rotor_command([w] * 4)
    sim.step(sim.dt_ctrl_s)
    return sim.thrust_n.copy(), sim.rotor_torque_nm.copy()


def test_static_coefficients_are_the_old_ones():
    print(f"\nK_T0 = {K_T0:.4f}, K_Q0 = {K_Q0:.5f} (D = {D} m); J_T0 = {J_T0}, J_Q0 = {J_Q0}")
    assert 0.05 < K_T0 < 0.3 and 0.005 < K_Q0 < 0.05  # the range of real open propellers
    # open-water efficiency J K_T / (2 pi K_Q) stays physical (< 1) over the thrusting range
    j = np.linspace(0.0, J_T0, 601)
    eta = j * k_t(j) / (2.0 * math.pi * k_q(j))
    print(f"peak open-water efficiency {eta.max():.3f} at J = {j[eta.argmax()]:.3f}")
    assert eta.max() < 0.6


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("z", [AIR_Z, WATER_Z])
def test_thrust_at_zero_inflow_is_the_static_coefficients(env1, backend, z):
    sim = make(env1, backend)
    rho = rho_at(z)
    w = 0.5 * P.max_rotor_speed(rho)
    T, Q = one_tick(sim, z, w, 0.0)
    n = w / (2.0 * math.pi)
    print(f"\n{backend} rho {rho}: w {w:.2f} rad/s, T {T[0]:.5f} N = k_f(rho) w^2 "
          f"{P.thrust_coeff(rho) * w * w:.5f} = rho n^2 D^4 K_T0 {rho * n * n * D**4 * K_T0:.5f}")
    np.testing.assert_allclose(T, P.thrust_coeff(rho) * w * w, rtol=1e-12)
    np.testing.assert_allclose(Q, P.moment_constant_m * T, rtol=1e-12)
    np.testing.assert_allclose(T, rho * n * n * D**4 * K_T0, rtol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("z", [AIR_Z, WATER_Z])
def test_thrust_and_torque_fall_with_inflow_as_k_t_of_j(env1, backend, z):
    sim = make(env1, backend)
    rho = rho_at(z)
    w = 0.5 * P.max_rotor_speed(rho)
    n = w / (2.0 * math.pi)
    T0, _ = one_tick(sim, z, w, 0.0)
    print()
    for j in (-0.2, 0.1, 0.3, J_T0, 0.8):
        v = j * n * D
        T, Q = one_tick(sim, z, w, v)
        want_t = rho * n * n * D**4 * k_t(j)
        want_q = rho * n * n * D**5 * k_q(j)
        print(f"{backend} rho {rho}: J {j:+.2f} (V_a {v:+.3f} m/s): T/T0 {T[0] / T0[0]:.4f} "
              f"(1 - J/J_T0 = {1 - j / J_T0:.4f}), Q {Q[0]:.5f} N m (K_Q(J) says {want_q:.5f})")
        np.testing.assert_allclose(T, want_t, rtol=1e-9, atol=1e-12 * T0[0])
        np.testing.assert_allclose(Q, want_q, rtol=1e-9)
    # rolling at p rad/s, the rotors on the +y side move up (inflow), the -y side down
    sim.reset((0.0, 0.0, z), rotor_speed_radps=w)
    sim.d.qvel[3] = 0.5
    sim.set_rotor_command([w] * 4)
    sim.step(sim.dt_ctrl_s)
    y = np.array(P.rotor_positions_m())[:, 1]
    v_ax = 0.5 * y
    np.testing.assert_allclose(sim.thrust_n, rho * n * n * D**4 * k_t(v_ax / (n * D)), rtol=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_reverse_thrust_is_the_stated_fraction(env1, backend):
    sim = make(env1, backend)
    w = 0.5 * P.max_rotor_speed(RHO_WATER_KGPM3)
    Tf, Qf = one_tick(sim, WATER_Z, w, 0.0)
    Tr, Qr = one_tick(sim, WATER_Z, -w, 0.0)
    print(f"\n{backend}: ahead {Tf[0]:.4f} N, astern {Tr[0]:.4f} N at |w| {w:.2f} rad/s: "
          f"ratio {-Tr[0] / Tf[0]:.4f} (stated {P.prop_reverse_ratio}); torque ratio {-Qr[0] / Qf[0]:.4f}")
    np.testing.assert_allclose(-Tr / Tf, P.prop_reverse_ratio, rtol=1e-12)
    np.testing.assert_allclose(-Qr / Qf, P.prop_reverse_ratio, rtol=1e-12)
    # astern, the prop's own advance is -V_a: moving along +z a reversed prop pushes harder
    n = w / (2.0 * math.pi)
    v = 0.2 * n * D
    Tr2, _ = one_tick(sim, WATER_Z, -w, v)
    np.testing.assert_allclose(Tr2, Tr * (1.0 + 0.2 / J_T0), rtol=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_motor_settles_by_the_load_factor_in_water(env1, backend):
    """At 500 Hz control one tick is 2 ms; the time constant is read off the first tick's rise."""
    taus = {}
    for name, z in (("air", AIR_Z), ("water", WATER_Z)):
        sim = make(env1, backend, control_hz=500.0)
        rho = rho_at(z)
        wc = 0.5 * P.max_rotor_speed(rho)
        sim.reset((0.0, 0.0, z), rotor_speed_radps=0.0)
        sim.freeze()
        sim.set_rotor_command([wc] * 4)
        sim.step(sim.dt_ctrl_s)
        taus[name] = -sim.dt_ctrl_s / math.log(1.0 - sim.rotor_speed_radps[0] / wc)
    ratio = taus["water"] / taus["air"]
    stated = math.sqrt(RHO_AIR_KGPM3 / RHO_WATER_KGPM3)
    print(f"\n{backend}: tau_up air {taus['air'] * 1e3:.3f} ms, water {taus['water'] * 1e3:.4f} ms: "
          f"water/air {ratio:.5f} (sqrt(rho_air / rho_water) = {stated:.5f}, 1/{1 / stated:.1f})")
    assert taus["air"] == pytest.approx(P.motor_tau_up_s, rel=1e-9)
    assert ratio == pytest.approx(stated, rel=1e-9)


def test_the_controller_allocates_with_the_same_propeller_model():
    """huauv_allocate inverts the sim's T(w, V_a) (sim.medium.rotor_thrust) for each rotor's
    axial inflow: the rotor speeds it commands give the allocated thrusts in the sim's model to
    1e-9, in both media and both inflow signs; at V_a = 0 they are the static sqrt(f / k_f)."""
    from controllers import dynamics as dyn
    from controllers.native import load_kernel
    from sim import medium

    alloc = load_kernel("huauv_allocate")
    pv = dyn.vehicle_vector(P)
    worst = 0.0
    print()
    for wet, T in ((0.0, P.weight_n), (1.0, 0.5 * P.weight_n), (1.0, -2.0)):
        rho = RHO_AIR_KGPM3 + wet * (RHO_WATER_KGPM3 - RHO_AIR_KGPM3)
        for v in (-0.3, -0.05, 0.0, 0.05, 0.25):
            v_ax = np.array([v, 0.5 * v, -0.5 * v, 0.0])
            ins = (T, [0.05, -0.03, 0.0], np.full(4, wet), v_ax, pv)
            for buf, val in zip(alloc.inputs, ins, strict=True):
                buf[:] = val
            alloc()
            w, f = alloc.outputs[0].copy(), alloc.outputs[1].copy()
            t_sim, _ = medium.rotor_thrust(P, np.full(4, rho), w * np.abs(w), np.abs(w), v_ax)
            # the allocation inverts the sim's thrust, astern loss included
            err = np.abs(t_sim - f).max() / (1.0 + np.abs(f).max())
            worst = max(worst, err)
            if v == 0.0:
                eta = np.where(f < 0.0, P.prop_reverse_ratio, 1.0)
                np.testing.assert_allclose(w, np.sign(f) * np.sqrt(np.abs(f) / (eta * P.thrust_coeff(rho))),
                                           rtol=1e-12)
            print(f"wet {wet:.0f} T {T:+.2f} N, V_a {v:+.2f} m/s: w {np.round(w, 2)} rad/s, "
                  f"sim thrust {np.round(t_sim, 4)} N, allocated {np.round(f, 4)} N")
    print(f"worst relative mismatch {worst:.2e}")
    assert worst < 1e-9
