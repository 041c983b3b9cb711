"""The CasADi vehicle model (controllers.dynamics): physical truths, from controllers.params."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controllers import dynamics as dyn
from controllers.params import (
    DEFAULT_VEHICLE,
    GRAVITY_MPS2,
    RHO_AIR_KGPM3,
    RHO_WATER_KGPM3,
)

F = dyn.model_functions()
P = dyn.vehicle_vector(DEFAULT_VEHICLE)
LEVEL = np.array([1.0, 0.0, 0.0, 0.0])


def xdot(x, w, wet=(0, 0, 0, 0), s=0.0, v_medium=(0, 0, 0), p=P):
    return np.asarray(F["state_derivative_fn"](x, w, np.asarray(wet, float), s, v_medium, p)).ravel()


def state(v=(0, 0, 0), q=LEVEL, omega=(0, 0, 0)):
    return np.concatenate([[0, 0, 1.0], v, q, omega])


def test_vector_comes_from_params():
    V = dyn.VEHICLE_LAYOUT.unpack(P)
    p = DEFAULT_VEHICLE
    assert V["mass_kg"] == p.mass_kg
    assert V["kf_water"] == pytest.approx(p.thrust_coeff(RHO_WATER_KGPM3), rel=1e-15)
    assert V["w_max_water"] == pytest.approx(p.max_rotor_speed(RHO_WATER_KGPM3), rel=1e-15)
    assert V["w_min_water"] == pytest.approx(p.min_rotor_speed(RHO_WATER_KGPM3), rel=1e-15)
    assert V["w_min_air"] == 0.0
    assert V["buoyancy_full_n"] == pytest.approx(p.full_buoyancy_n, rel=1e-15)
    np.testing.assert_allclose(np.asarray(V["rotor_pos_m"]).reshape(4, 3), p.rotor_positions_m())


def test_hover_in_air_is_an_equilibrium():
    w = np.full(4, DEFAULT_VEHICLE.hover_rotor_speed_air_radps())
    np.testing.assert_allclose(xdot(state(), w), 0.0, atol=1e-12)


def test_heavier_vehicle_sinks_at_the_old_hover_speed():
    """A different VehicleParams enters only through P: no vehicle number is baked in."""
    heavy = dataclasses.replace(DEFAULT_VEHICLE, mass_kg=2.5)
    w = np.full(4, DEFAULT_VEHICLE.hover_rotor_speed_air_radps())
    az = xdot(state(), w, p=dyn.vehicle_vector(heavy))[5]
    assert az == pytest.approx(DEFAULT_VEHICLE.weight_n / 2.5 - GRAVITY_MPS2, rel=1e-12)


def test_submerged_vehicle_moves_on_net_buoyancy_against_added_mass():
    p = DEFAULT_VEHICLE
    az = xdot(state(), np.zeros(4), wet=(1, 1, 1, 1), s=1.0)[5]
    assert az == pytest.approx(p.net_buoyancy_n / (p.mass_kg + p.added_mass_kg[2]), rel=1e-12)
    assert p.net_buoyancy_n == pytest.approx(p.net_buoyancy_fraction * p.weight_n, rel=1e-12)


def test_thrust_scales_with_density_and_reverses_in_water():
    th_air, _ = F["rotor_thrust_fn"](np.full(4, 50.0), np.zeros(4), P)
    th_wat, re_wat = F["rotor_thrust_fn"](np.full(4, -50.0), np.ones(4), P)
    th_air, th_wat, re_wat = (np.asarray(a).ravel() for a in (th_air, th_wat, re_wat))
    # reversed, the prop gives prop_reverse_ratio of its ahead thrust (sim.medium.rotor_thrust)
    np.testing.assert_allclose(
        th_wat, -th_air * RHO_WATER_KGPM3 / RHO_AIR_KGPM3 * DEFAULT_VEHICLE.prop_reverse_ratio, rtol=1e-12)
    spin = np.asarray(DEFAULT_VEHICLE.rotor_spin, float)
    np.testing.assert_allclose(re_wat, -spin * DEFAULT_VEHICLE.moment_constant_m * th_wat)


def test_rotor_limits_same_thrust_in_both_media_forward_only_in_air():
    wmin, wmax, fmin, fmax = (
        np.asarray(a).ravel() for a in F["rotor_limits_fn"](np.array([0, 0, 1, 1.0]), P)
    )
    p = DEFAULT_VEHICLE
    np.testing.assert_allclose(wmax[:2], p.max_rotor_speed(RHO_AIR_KGPM3))
    np.testing.assert_allclose(wmax[2:], p.max_rotor_speed(RHO_WATER_KGPM3))
    w_rev = p.min_rotor_speed(RHO_WATER_KGPM3)
    assert w_rev == -p.max_rotor_speed(RHO_WATER_KGPM3)
    np.testing.assert_allclose(wmin, [0, 0, w_rev, w_rev])
    np.testing.assert_allclose(fmax, p.max_thrust_per_rotor_n, rtol=1e-12)
    # astern at the same speed limit: prop_reverse_ratio of the ahead thrust
    f_rev = -p.prop_reverse_ratio * p.max_thrust_per_rotor_n
    np.testing.assert_allclose(fmin, [0, 0, f_rev, f_rev])


def test_allocation_matrix_equal_thrusts_no_torque_and_diagonal_pairs_yaw():
    M = np.asarray(F["allocation_matrix_fn"](P))
    np.testing.assert_allclose(M @ np.ones(4), [4, 0, 0, 0], atol=1e-15)
    # Rotors 0 and 1 (spin +1) up, 2 and 3 down: pure yaw, negative (reaction -spin km f).
    wrench = M @ np.array([1.0, 1.0, -1.0, -1.0])
    np.testing.assert_allclose(wrench[:3], 0.0, atol=1e-15)
    assert wrench[3] == pytest.approx(-4 * DEFAULT_VEHICLE.moment_constant_m)
    # Thrust f along +z at r = (x, y, z) gives the torque r x (0, 0, f) = (y f, -x f, 0).
    x0, y0, _ = DEFAULT_VEHICLE.rotor_positions_m()[0]
    np.testing.assert_allclose(M[1:3, 0], [y0, -x0])


def test_drag_opposes_motion_and_blends_with_submersion():
    for s in (0.0, 0.5, 1.0):
        f, _ = F["medium_wrench_fn"](LEVEL, np.array([0.25, 0, 0]), np.zeros(3), s, np.zeros(3), P)
        fx = float(np.asarray(f).ravel()[0])
        d = DEFAULT_VEHICLE
        lin = (1 - s) * d.air_drag.lin_nspm[0] + s * d.water_drag.lin_nspm[0]
        quad = (1 - s) * d.air_drag.quad_ns2pm2[0] + s * d.water_drag.quad_ns2pm2[0]
        assert fx == pytest.approx(-(lin * 0.25 + quad * 0.0625), rel=1e-12)


def test_buoyancy_moment_restores_level():
    roll = 0.3
    q = np.array([math.cos(roll / 2), math.sin(roll / 2), 0, 0])
    _, t = F["medium_wrench_fn"](q, np.zeros(3), np.zeros(3), 1.0, np.zeros(3), P)
    assert float(np.asarray(t).ravel()[0]) < 0  # rolled right-wing-down (+x roll) is pushed back
    expected = DEFAULT_VEHICLE.cob_height_m * DEFAULT_VEHICLE.full_buoyancy_n * math.sin(roll)
    assert float(np.asarray(t).ravel()[0]) == pytest.approx(-expected, rel=1e-12)
