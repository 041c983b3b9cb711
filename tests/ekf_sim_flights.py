"""Flights in the real simulator for the EKF tests (MuJoCo sim, geometric controller, nav
sensors with a controllers.noise profile), the filter fed through `EkfLocalizer` as the env feeds it.

The guidance flies straight at each waypoint at the task's speed limit (0.25 m/s) on the true
position, yaw along the track: the filter is under test here, not the navigator, so its errors
never steer the vehicle.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np


@dataclass
class SimFlight:
    t_s: np.ndarray  # (N,) at each 0.2 s step
    truth: np.ndarray  # (N, 9) position, velocity, accelerometer bias (the sim's)
    x: np.ndarray  # (N, 9)
    P: np.ndarray  # (N, 9, 9)
    reached: int  # waypoints reached
    contacts: int
    ekf: object
    dead_reckoning: np.ndarray | None = None  # (N,) the filter's flag at each step
    dropout_s: tuple[float, float] | None = None

    @property
    def error(self) -> np.ndarray:
        return self.x - self.truth

    def nees(self, idx=slice(0, 9)) -> np.ndarray:
        e = self.error[:, idx]
        return np.einsum("ki,ki->k", e, np.linalg.solve(self.P[:, idx, idx], e[..., None])[..., 0])

    def rmse(self, mask=None) -> float:
        e = self.error[:, :3] if mask is None else self.error[mask, :3]
        return float(np.sqrt(np.mean(np.sum(e**2, 1))))


def fly(
    route,
    start,
    seed: int,
    scenario: str = "env1",
    noise: str = "tank",
    max_time_s: float = 200.0,
    reach_m: float = 0.15,
    dropout_below_z: float | None = None,
    dropout_s: float = 5.0,
) -> SimFlight | tuple[SimFlight, SimFlight]:
    """One seeded flight through `route`. With dropout_below_z, a second filter, a copy of the
    first at the start, runs on the same messages less every aiding one (positioning, USBL,
    depth, barometer) for dropout_s from the moment the vehicle first passes below that height:
    returns (nominal, dropped)."""
    from controllers.geometric import GeometricController
    from controllers.measurements import AttitudeSample, ImuSample
    from controllers.types import VelocitySetpoint
    from huauv_stack.learn.localization import EkfLocalizer
    from sim.scenario import load_scenario
    from sim.simulator import SimConfig, Simulator

    sim = Simulator(load_scenario(scenario), SimConfig(noise=noise), seed=seed)
    sim.reset(tuple(start))
    ctrl = GeometricController(sim.p)
    loc = EkfLocalizer(noise, log_innovations=True)
    loc.reset(sim)
    filters = [loc.ekf]
    if dropout_below_z is not None:
        filters.append(copy.deepcopy(loc.ekf))
    drop_t0 = None
    route = [np.asarray(w, float) for w in route]
    wi, yaw = 0, 0.0
    ts, truth, contacts = [], [], 0
    xs: list[list[np.ndarray]] = [[] for _ in filters]
    Ps: list[list[np.ndarray]] = [[] for _ in filters]
    dr: list[list[bool]] = [[] for _ in filters]
    dt = sim.dt_ctrl_s
    while wi < len(route) and sim.time_s < max_time_s:
        d = route[wi] - sim.d.qpos[0:3]
        dist = float(np.linalg.norm(d))
        if dist < reach_m:
            wi += 1
            continue
        if math.hypot(d[0], d[1]) > 0.3:
            yaw = math.atan2(d[1], d[0])
        sp = VelocitySetpoint(velocity_mps=d / dist * min(0.25, dist), yaw_rad=yaw)
        sim.set_controller(lambda s, t, sp=sp: ctrl.update(s, sp, dt)[0])
        sim.step(0.2)
        contacts += bool(sim.in_contact())
        if len(filters) == 1:
            loc.update(sim)  # the env's path
        else:
            msgs = sim.drain_measurements()
            if drop_t0 is None and sim.d.qpos[2] < dropout_below_z:
                drop_t0 = sim.time_s - 0.2
            filters[0].process_all(msgs)
            if drop_t0 is not None and drop_t0 <= sim.time_s < drop_t0 + dropout_s:
                msgs = [m for m in msgs if isinstance(m, ImuSample | AttitudeSample)]
            filters[1].process_all(msgs)
        ts.append(sim.time_s)
        truth.append(np.r_[sim.d.qpos[0:3], sim.d.qvel[0:3], sim.nav.accel_bias])
        for i, f in enumerate(filters):
            xs[i].append(f.x.copy())
            Ps[i].append(f.P.copy())
            dr[i].append(f.dead_reckoning)
    out = [
        SimFlight(
            np.array(ts), np.array(truth), np.array(xs[i]), np.array(Ps[i]), wi, contacts, f,
            np.array(dr[i]),
        )
        for i, f in enumerate(filters)
    ]
    if len(out) == 1:
        return out[0]
    out[1].dropout_s = (drop_t0, drop_t0 + dropout_s)
    return out[0], out[1]
