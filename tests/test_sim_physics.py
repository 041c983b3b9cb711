"""Medium physics against analytic answers, on the real MuJoCo model."""

import dataclasses
import math

import numpy as np
import pytest

from controllers.params import DEFAULT_VEHICLE, RHO_AIR_KGPM3, RHO_WATER_KGPM3
from sim.generator import generate_scenario
from sim.medium import terminal_velocity
from sim.scenario import builtin_names, load_scenario
from sim.simulator import SimConfig, Simulator


def make(scn, **kw):
    return Simulator(scn, SimConfig(nav_sensors=False, **kw))


@pytest.mark.parametrize("name", builtin_names() + [f"proc{s}" for s in range(5)])
def test_scene_compiles_and_steps_without_warnings(name):
    scn = load_scenario(name) if name in builtin_names() else generate_scenario(int(name[4:]))
    sim = make(scn)
    start = next(iter(scn.tasks.values())).start
    sim.reset(start)
    sim.set_rotor_command([sim.p.hover_rotor_speed_air_radps()] * 4)
    sim.step(1.0)
    assert sim.check_warnings() == {}
    assert np.all(np.isfinite(sim.d.qpos))


def test_control_period_must_divide_physics_step():
    with pytest.raises(ValueError, match="whole multiple"):
        SimConfig(control_hz=200.0).physics_steps_per_tick()
    assert SimConfig(control_hz=100.0).physics_steps_per_tick() == 5
    assert SimConfig(control_hz=500.0).physics_steps_per_tick() == 1


def test_hover_at_analytic_rotor_speed_holds_altitude(env1):
    sim = make(env1)
    p = sim.p
    w_hover = math.sqrt(p.mass_kg * 9.81 / (4 * p.thrust_coeff_air_nps2))
    assert w_hover == pytest.approx(p.hover_rotor_speed_air_radps())
    sim.reset((0.0, 0.0, 2.5), rotor_speed_radps=w_hover)
    sim.set_rotor_command([w_hover] * 4)
    zs = []
    for _ in range(50):
        sim.step(0.02)
        zs.append(sim.state().position_m[2])
    assert max(abs(z - 2.5) for z in zs) < 0.01
    # and 1 % less speed does fall: the number is not trivially held
    sim.reset((0.0, 0.0, 2.5), rotor_speed_radps=w_hover)
    sim.set_rotor_command([0.99 * w_hover] * 4)
    sim.step(1.0)
    assert sim.state().position_m[2] < 2.5 - 0.05


def test_motors_off_in_water_reach_analytic_terminal_velocity(env1):
    sim = make(env1)
    p = sim.p
    sim.reset((0.0, 0.0, -0.2), rotor_speed_radps=0.0)
    sim.set_rotor_command([0.0] * 4)
    sim.step(4.5)  # about 9 heave time constants, stopping short of the floor
    vz = sim.state().velocity_mps[2]
    assert sim.submerged_fraction == 1.0
    # net buoyancy (trimmed heavy: -18 % of weight) against linear + quadratic heave drag
    f = p.net_buoyancy_n
    v_t = math.copysign(terminal_velocity(p.water_drag.lin_nspm[2], p.water_drag.quad_ns2pm2[2], abs(f)), f)
    assert v_t < 0
    print(f"terminal heave velocity {vz:.6f} m/s, analytic {v_t:.6f} m/s")
    assert vz == pytest.approx(v_t, rel=1e-3)


def test_half_submerged_hull_feels_half_buoyancy(env1):
    sim = make(env1)
    full = sim.p.full_buoyancy_n
    sim.reset((0.0, 0.0, env1.tank.water_z), rotor_speed_radps=0.0)
    assert sim.submerged_fraction == pytest.approx(0.5, abs=1e-12)
    assert sim.buoyancy_n[2] == pytest.approx(0.5 * full, rel=1e-9)
    sim.reset((0.0, 0.0, -1.0), rotor_speed_radps=0.0)
    assert sim.buoyancy_n[2] == pytest.approx(full, rel=1e-9)
    sim.reset((0.0, 0.0, 1.0), rotor_speed_radps=0.0)
    assert sim.buoyancy_n[2] == 0.0


def test_floats_at_archimedes_draft(env1):
    """Motors off at the surface, a vehicle trimmed buoyant (+1.5 %) settles where buoyancy
    equals weight; the default trim (-18 %) sinks."""
    buoyant = dataclasses.replace(DEFAULT_VEHICLE, net_buoyancy_fraction=0.015)
    sim = make(env1, params=buoyant)
    sim.reset((0.0, 0.0, -0.02), rotor_speed_radps=0.0)
    sim.set_rotor_command([0.0] * 4)
    sim.step(60.0)  # 10.3 kg of heave added mass on a float with no wave damping: slow
    expected = 1.0 / (1.0 + sim.p.net_buoyancy_fraction)
    print(f"draft fraction {sim.submerged_fraction:.5f}, Archimedes {expected:.5f}")
    assert sim.submerged_fraction == pytest.approx(expected, abs=0.005)
    assert abs(sim.state().velocity_mps[2]) < 1e-3
    heavy = make(env1)
    heavy.reset((0.0, 0.0, -0.02), rotor_speed_radps=0.0)
    heavy.step(2.0)
    assert heavy.state().position_m[2] < -0.2 and heavy.submerged_fraction == 1.0


def test_tilted_hull_is_righted_by_buoyancy(env1):
    """Centre of buoyancy above the CoM: a rolled, submerged, unpowered hull rolls back."""
    sim = make(env1)
    sim.reset((0.0, 0.0, -0.8), rotor_speed_radps=0.0)
    roll = math.radians(20)
    sim.d.qpos[3:7] = (math.cos(roll / 2), math.sin(roll / 2), 0, 0)
    sim.set_rotor_command([0.0] * 4)
    sim.step(0.5)
    R = sim.rotation()
    assert math.degrees(math.acos(R[2, 2])) < 20.0 - 2.0


def test_rotor_thrust_scales_with_medium_density(env1):
    w = 50.0  # below the underwater speed limit
    thrusts = {}
    for z in (2.5, -0.8):
        sim = make(env1)
        sim.reset((0.0, 0.0, z), rotor_speed_radps=w)
        sim.freeze()
        sim.set_rotor_command([w] * 4)
        sim.step(0.5)
        thrusts[z] = sim.thrust_n.copy()
    ratio = thrusts[-0.8] / thrusts[2.5]
    np.testing.assert_allclose(ratio, RHO_WATER_KGPM3 / RHO_AIR_KGPM3, rtol=1e-9)
    np.testing.assert_allclose(thrusts[2.5], sim.p.thrust_coeff_air_nps2 * w * w, rtol=1e-9)


def test_underwater_rotor_speed_limit_keeps_max_thrust(env1):
    sim = make(env1)
    p = sim.p
    sim.reset((0.0, 0.0, -0.8), rotor_speed_radps=0.0)
    sim.freeze()
    sim.set_rotor_command([p.max_rotor_speed_air_radps] * 4)
    sim.step(0.5)
    w_max_water = p.max_rotor_speed_air_radps * math.sqrt(RHO_AIR_KGPM3 / RHO_WATER_KGPM3)
    np.testing.assert_allclose(sim.rotor_speed_radps, w_max_water, rtol=1e-6)
    np.testing.assert_allclose(sim.thrust_n, p.max_thrust_per_rotor_n, rtol=1e-5)


def test_motor_lag_time_constants(env1):
    sim = make(env1)
    p = sim.p
    sim.reset((0.0, 0.0, 2.5), rotor_speed_radps=0.0)
    sim.freeze()
    sim.set_rotor_command([1000.0] * 4)
    sim.step(0.01)  # one tick of 10 ms, speeding up with tau_up
    np.testing.assert_allclose(sim.rotor_speed_radps, 1000 * (1 - math.exp(-0.01 / p.motor_tau_up_s)), rtol=1e-9)
    sim.step(0.5)
    sim.set_rotor_command([0.0] * 4)
    w0 = sim.rotor_speed_radps.copy()
    sim.step(0.01)
    np.testing.assert_allclose(sim.rotor_speed_radps, w0 * math.exp(-0.01 / p.motor_tau_down_s), rtol=1e-9)


def test_rotors_cross_the_surface_one_by_one(env1):
    """Tilted at the surface, the low rotors are in water and the high ones in air."""
    sim = make(env1)
    pitch = math.radians(15)
    sim.reset((0.0, 0.0, 0.0), rotor_speed_radps=0.0)
    sim.d.qpos[3:7] = (math.cos(pitch / 2), 0, math.sin(pitch / 2), 0)
    sim.freeze()
    sim.step(0.01)
    st = sim.state()
    # positive pitch (about +y) lowers the front rotors (x > 0)
    xs = np.array(sim.p.rotor_positions_m())[:, 0]
    assert all(st.rotor_in_water[i] == (xs[i] > 0) for i in range(4))


def test_wind_gusts_are_ou_with_stated_std(env1):
    sim = Simulator(env1, SimConfig(nav_sensors=False, wind=True, wind_sigma_mps=0.8, wind_tau_s=1.0))
    rng = np.random.default_rng(0)
    samples = np.array([sim.wind.step(0.01, rng).copy() for _ in range(60000)])
    assert samples.std(axis=0) == pytest.approx([0.8] * 3, rel=0.1)
    lag = int(1.0 / 0.01)
    ac = np.corrcoef(samples[:-lag, 0], samples[lag:, 0])[0, 1]
    assert ac == pytest.approx(math.exp(-1.0), abs=0.1)


def test_wind_pushes_a_hovering_vehicle(env1):
    sim = Simulator(env1, SimConfig(nav_sensors=False, wind=True, wind_mean_mps=(3.0, 0.0, 0.0), wind_sigma_mps=0.0))
    sim.reset((0.0, 0.0, 2.5))
    sim.set_rotor_command([sim.p.hover_rotor_speed_air_radps()] * 4)
    sim.step(1.0)
    assert sim.state().velocity_mps[0] > 0.1


def test_current_pushes_a_submerged_vehicle(env1):
    sim = Simulator(env1, SimConfig(nav_sensors=False, current_mps=(0.0, 0.3, 0.0)))
    sim.reset((0.0, 0.0, -0.8), rotor_speed_radps=0.0)
    sim.step(3.0)
    assert sim.state().velocity_mps[1] > 0.1
