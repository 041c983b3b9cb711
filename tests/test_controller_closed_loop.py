"""Closed loop against the real MuJoCo simulator (sim.simulator): the geometric controller at
100 Hz on the true state, physics at 500 Hz, wind off unless stated.

    .venv/bin/python tests/test_controller_closed_loop.py   # prints every figure below

Figures asserted (bounds stated here, measured values in docs/controllers.md):
- hover in air and depth hold underwater: drift < 5 cm over 10 s; a buoyancy the controller's
  model lacks (0.28 N) is integrated out (final depth error < 5 mm);
- 0.25 m/s forward step in air, and in water with the default water set (tilt limit 25 deg,
  the vehicle trimmed 18 % heavy): overshoot < 20 %, steady-state error < 0.02 m/s, rise time
  (10-90 %) < 2 s, depth or altitude kept within 0.15 m;
- dive from +1 m to -0.5 m and climb back out at 0.25 m/s, with and without 0.25 m/s forward:
  no contact, tilt < 30 deg, altitude error against the reference trajectory < 0.10 m while
  the hull is within 0.25 m of the surface;
- OU wind in air (sigma 0.5 m/s, tau 2 s), hovering, and cruising at 0.25 m/s into a 1 m/s
  mean headwind: position error against the reference RMS < 0.10 m, max < 0.30 m, velocity
  error RMS < 0.10 m/s.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np
import pytest

pytest.importorskip("mujoco")

from controllers.gains import ControllerGains  # noqa: E402
from controllers.geometric import GeometricController  # noqa: E402
from controllers.params import DEFAULT_VEHICLE  # noqa: E402
from controllers.types import VelocitySetpoint  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.simulator import SimConfig, Simulator  # noqa: E402

HZ = 100.0
V_STEP = 0.25
CROSS_BAND_M = 0.25  # "through the crossing": hull centre within this of the surface
CROSS_ALT_BOUND_M = 0.10


@dataclass(frozen=True)
class Flight:
    t: np.ndarray
    p: np.ndarray  # (n, 3)
    v: np.ndarray  # (n, 3)
    tilt_deg: np.ndarray
    s: np.ndarray
    water: np.ndarray  # controller's medium mode
    sp: np.ndarray  # (n, 3) velocity setpoint
    contact: bool
    all_valid: bool
    water_z: float
    dt_s: float


def fly(start, setpoint, duration_s, gains=None, wind=False, seed=0, wind_mean=(0, 0, 0),
        ctrl_params=None, hz=None) -> Flight:
    """ctrl_params: the VehicleParams the controller believes (default: the sim's own)."""
    scn = load_scenario("env1")
    cfg = SimConfig(control_hz=hz or HZ, wind=wind, wind_mean_mps=tuple(wind_mean), nav_sensors=False)
    sim = Simulator(scn, cfg, seed=seed)
    sim.reset(position_m=start, yaw_rad=0.0)
    ctrl = GeometricController(ctrl_params or sim.p, gains=gains)
    dt = sim.dt_ctrl_s
    rows, sps, flags = [], [], {"contact": False, "valid": True}

    def hook(state, t):
        sp = setpoint(t)
        cmd, st = ctrl.update(state, sp, dt)
        flags["valid"] &= st.valid
        return cmd

    sim.set_controller(hook)
    n = int(round(duration_s / dt))
    for _ in range(n):
        sim.step(dt)
        st = sim.state()
        R = sim.rotation()
        flags["contact"] |= sim.in_contact()
        rows.append((sim.time_s, *st.position_m, *st.velocity_mps,
                     math.degrees(math.acos(max(-1.0, min(1.0, R[2, 2])))), st.submerged_fraction,
                     ctrl._mem[7]))
        sps.append(np.nan_to_num(setpoint(sim.time_s).velocity_mps))
    a = np.asarray(rows)
    return Flight(a[:, 0], a[:, 1:4], a[:, 4:7], a[:, 7], a[:, 8], a[:, 9], np.asarray(sps),
                  flags["contact"], flags["valid"], scn.tank.water_z, dt)


def reference_trajectory(f: Flight, p0: float, axis: int, tau_s: float) -> np.ndarray:
    """The intended path on one axis: the setpoint through the documented first-order velocity
    model (time constant tau_s), integrated from p0. Computed here, not read from the controller."""
    dt = f.dt_s
    a = 1.0 - math.exp(-dt / tau_s)
    v, p, out = 0.0, p0, []
    for vs in f.sp[:, axis]:
        v_new = v + a * (vs - v)
        p += 0.5 * dt * (v + v_new)
        v = v_new
        out.append(p)
    return np.asarray(out)


def step_metrics(f: Flight, t_step: float, target: float) -> dict:
    m = f.t >= t_step
    t, v = f.t[m] - t_step, f.v[m, 0]
    t10 = t[np.argmax(v >= 0.1 * target)]
    t90 = t[np.argmax(v >= 0.9 * target)]
    tail = v[t >= t[-1] - 2.0]
    return {
        "rise_time_s": float(t90 - t10),
        "overshoot_pct": float(100.0 * (v.max() - target) / target),
        "ss_error_mps": float(abs(tail.mean() - target)),
    }


# --- the flights (each a few hundred ms of wall clock; cached for the tests and the report) --

def const(v):
    sp = VelocitySetpoint(np.asarray(v, float))
    return lambda t: sp


def step_at(t0, v):
    zero, on = VelocitySetpoint(np.zeros(3)), VelocitySetpoint(np.asarray(v, float))
    return lambda t: on if t >= t0 else zero


def dive_and_climb(vx):
    """+1 m -> -0.5 m at 0.25 m/s, hold 3 s, back to +1 m: 6 s + 3 s + 6 s after 1 s of hover."""
    sps = [VelocitySetpoint(np.array([vx, 0.0, vz])) for vz in (0.0, -0.25, 0.0, 0.25)]
    return lambda t: sps[0 if t < 1 else 1 if t < 7 else 2 if t < 10 else 3 if t < 16 else 0]


@functools.cache
def flight(name: str) -> Flight:
    return {
        "hover_air": lambda: fly((0, 0, 2.5), const([0, 0, 0]), 10.0),
        "hold_water": lambda: fly((0, 0, -1.0), const([0, 0, 0]), 10.0),
        # The controller believes the vehicle 1.5 % of its weight (0.28 N) heavier than it is.
        "hold_water_buoyancy_error": lambda: fly(
            (0, 0, -1.0), const([0, 0, 0]), 20.0,
            ctrl_params=dataclasses.replace(
                DEFAULT_VEHICLE, net_buoyancy_fraction=DEFAULT_VEHICLE.net_buoyancy_fraction - 0.015)),
        "step_air": lambda: fly((-2, 0, 2.5), step_at(1.0, [V_STEP, 0, 0]), 9.0),
        "step_water": lambda: fly((-2, 0, -0.8), step_at(1.0, [V_STEP, 0, 0]), 12.0),
        "cross": lambda: fly((0, 0, 1.0), dive_and_climb(0.0), 17.0),
        "cross_forward": lambda: fly((-2.0, 0, 1.0), dive_and_climb(V_STEP), 17.0),
        "cross_forward_500hz": lambda: fly((-2.0, 0, 1.0), dive_and_climb(V_STEP), 17.0, hz=500),
        "wind_hover": lambda: fly((0, 0, 2.5), const([0, 0, 0]), 30.0, wind=True, seed=1),
        # 1 m/s mean headwind plus the gusts, cruising at 0.25 m/s.
        "wind_forward": lambda: fly((-3.5, 0, 2.5), const([V_STEP, 0, 0]), 25.0, wind=True,
                                    seed=2, wind_mean=(-1.0, 0.0, 0.0)),
    }[name]()


def drift_m(f: Flight) -> float:
    return float(np.max(np.linalg.norm(f.p - f.p[0], axis=1)))


def crossing_error_m(f: Flight) -> float:
    tau = ControllerGains().air.velocity_tau_s
    assert tau == ControllerGains().water.velocity_tau_s  # one reference model through the surface
    z_ref = reference_trajectory(f, f.p[0, 2], 2, tau)
    band = np.abs(f.p[:, 2] - f.water_z) < CROSS_BAND_M
    assert band.sum() > 50  # it really crossed (twice)
    return float(np.max(np.abs(f.p[band, 2] - z_ref[band])))


def wind_figures(f: Flight) -> tuple[float, float]:
    """RMS and max of the 3-D position error against the reference trajectory."""
    tau = ControllerGains().air.velocity_tau_s
    ref = np.stack([reference_trajectory(f, f.p[0, i], i, tau) for i in range(3)], axis=1)
    err = np.linalg.norm(f.p - ref, axis=1)
    return float(np.sqrt(np.mean(err**2))), float(err.max())


def wind_velocity_rms(f: Flight) -> float:
    m = f.t > 3.0  # after the start-up transient
    return float(np.sqrt(np.mean(np.sum((f.v[m] - f.sp[m]) ** 2, axis=1))))


# --- tests ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["hover_air", "hold_water"])
def test_hover_and_depth_hold_drift_under_5_cm(name):
    f = flight(name)
    assert f.all_valid and not f.contact
    assert drift_m(f) < 0.05
    expected_medium = 1.0 if name == "hold_water" else 0.0
    assert (f.water == expected_medium).all()


def test_integral_removes_a_buoyancy_model_error():
    """A 0.28 N buoyancy the model does not know would leave 0.28 / k_z = 4.7 cm of depth error
    under P/D control alone; the integral takes it out."""
    f = flight("hold_water_buoyancy_error")
    assert f.all_valid and not f.contact
    dz = f.p[:, 2] - f.p[0, 2]
    assert dz.max() < 0.05  # the transient peak stays under the P/D offset
    assert abs(dz[f.t > f.t[-1] - 2.0].mean()) < 0.005


@pytest.mark.parametrize("name", ["step_air", "step_water"])
def test_forward_velocity_step(name):
    f = flight(name)
    assert f.all_valid and not f.contact
    m = step_metrics(f, 1.0, V_STEP)
    assert m["overshoot_pct"] < 20.0, m
    assert m["ss_error_mps"] < 0.02, m
    assert m["rise_time_s"] < 2.0, m
    assert np.max(np.abs(f.p[:, 2] - f.p[0, 2])) < 0.15  # altitude / depth kept meanwhile
    if name == "step_water":
        assert f.tilt_deg.max() < 25.0 + 5.0  # the water set's lean limit, with its overshoot


@pytest.mark.parametrize("name", ["cross", "cross_forward", "cross_forward_500hz"])
def test_surface_crossing_down_and_up(name):
    f = flight(name)
    assert f.all_valid
    assert not f.contact
    assert f.tilt_deg.max() < 30.0
    assert f.p[:, 2].min() < -0.4 and f.p[-1, 2] > 0.9  # it went under and came back out
    assert (f.water == 1).any() and f.water[-1] == 0
    assert crossing_error_m(f) < CROSS_ALT_BOUND_M


@pytest.mark.parametrize("name", ["wind_hover", "wind_forward"])
def test_wind_tracking_error_stays_bounded(name):
    f = flight(name)
    assert f.all_valid and not f.contact
    rms, mx = wind_figures(f)
    assert rms < 0.10 and mx < 0.30, (rms, mx)
    assert wind_velocity_rms(f) < 0.10


# --- the report -----------------------------------------------------------------------------


def report() -> dict:
    out = {}
    for name in ("hover_air", "hold_water"):
        out[f"{name}_drift_m"] = drift_m(flight(name))
    f = flight("hold_water_buoyancy_error")
    out["buoyancy_error_peak_m"] = float(np.max(f.p[:, 2] - f.p[0, 2]))
    out["buoyancy_error_final_m"] = float(np.mean(f.p[f.t > f.t[-1] - 2.0, 2] - f.p[0, 2]))
    for name in ("step_air", "step_water"):
        for k, v in step_metrics(flight(name), 1.0, V_STEP).items():
            out[f"{name}_{k}"] = v
        out[f"{name}_max_tilt_deg"] = float(flight(name).tilt_deg.max())
    for name in ("cross", "cross_forward", "cross_forward_500hz"):
        f = flight(name)
        out[f"{name}_alt_error_m"] = crossing_error_m(f)
        out[f"{name}_max_tilt_deg"] = float(f.tilt_deg.max())
        out[f"{name}_contact"] = f.contact
    for name in ("wind_hover", "wind_forward"):
        rms, mx = wind_figures(flight(name))
        out[f"{name}_rms_m"], out[f"{name}_max_m"] = rms, mx
        out[f"{name}_velocity_rms_mps"] = wind_velocity_rms(flight(name))
    return out


if __name__ == "__main__":
    for k, v in report().items():
        print(f"{k:>36}: {v:.4f}" if isinstance(v, float) else f"{k:>36}: {v}")

