"""Air/water medium physics, as pure numpy functions of the vehicle pose and velocity.

MuJoCo's fluid model has one global density and no buoyancy, so the sim applies these itself
each control tick (zero-order hold over the physics sub-steps):
- buoyancy from the submerged volume fraction of the hull, at the centre of the submerged volume
  (plus the ballast offset cob_height_m), hence a restoring moment;
- linear + quadratic drag and angular damping, blended by the submerged fraction;
- added mass, blended the same way and applied as joint armature (inside MuJoCo's implicit mass
  matrix, so it is integrated stably however large it is against the rigid mass);
- per-rotor thrust scaled by the density at each rotor hub, with per-medium speed limits and the
  motor's asymmetric first-order lag;
- an Ornstein-Uhlenbeck wind in air and an optional current in water.
Frames: world z up; body FLU. See docs/physics.md for the parameters and their sources.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.params import RHO_AIR_KGPM3, RHO_WATER_KGPM3, VehicleParams

HULL_GRID = (4, 4, 6)  # sample cells of the hull volume for the submerged fraction


@dataclass(frozen=True)
class HullGrid:
    """Cell centres of the hull box, body frame, and the cell's vertical extent."""

    points_body: np.ndarray  # (3, N)
    cell_height_m: float


def hull_grid(p: VehicleParams, n=HULL_GRID) -> HullGrid:
    axes = [
        (np.arange(k) + 0.5) / k * s - s / 2 for k, s in zip(n, p.hull_size_m, strict=True)
    ]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=0).reshape(3, -1)
    return HullGrid(points_body=g, cell_height_m=p.hull_size_m[2] / n[2])


def submersion(
    grid: HullGrid, pos_w: np.ndarray, rot_wb: np.ndarray, water_z: float
) -> tuple[float, np.ndarray]:
    """Submerged volume fraction of the hull and the centroid of the submerged part (world).

    Each cell is submerged linearly over its own height, so the fraction is continuous in
    depth and exact for a level hull (half submerged gives exactly 0.5).
    """
    pts = rot_wb @ grid.points_body  # (3, N), relative to the CoM
    z = pts[2] + pos_w[2]
    # A tilted cell spans more height; |R_zz| of the cell's own vertical keeps it simple.
    h = grid.cell_height_m * max(abs(rot_wb[2, 2]), 0.3) + 1e-9
    w = np.clip((water_z - (z - h / 2)) / h, 0.0, 1.0)
    total = float(w.sum())
    frac = total / w.size
    if total <= 0.0:
        return 0.0, pos_w.copy()
    centroid = pos_w + (pts @ w) / total
    return frac, centroid


def buoyancy_wrench(
    p: VehicleParams, frac: float, centroid_w: np.ndarray, pos_w: np.ndarray, rot_wb: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Force (world) and torque about the CoM (world) of buoyancy."""
    f = np.array([0.0, 0.0, frac * p.full_buoyancy_n])
    if frac <= 0.0:
        return f, np.zeros(3)
    cob = centroid_w + rot_wb[:, 2] * p.cob_height_m
    return f, np.cross(cob - pos_w, f)


def drag_wrench(
    p: VehicleParams,
    frac: float,
    rot_wb: np.ndarray,
    vel_w: np.ndarray,
    omega_b: np.ndarray,
    wind_w: np.ndarray,
    current_w: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Drag force (world) and damping torque (world), blended by the submerged fraction."""
    a, w = p.air_drag, p.water_drag
    v_air_b = rot_wb.T @ (vel_w - wind_w)
    v_wat_b = rot_wb.T @ (vel_w - current_w)
    fa = -(np.asarray(a.lin_nspm) * v_air_b + np.asarray(a.quad_ns2pm2) * np.abs(v_air_b) * v_air_b)
    fw = -(np.asarray(w.lin_nspm) * v_wat_b + np.asarray(w.quad_ns2pm2) * np.abs(v_wat_b) * v_wat_b)
    ta = -(np.asarray(a.ang_lin_nmsprad) * omega_b + np.asarray(a.ang_quad_nms2prad2) * np.abs(omega_b) * omega_b)
    tw = -(np.asarray(w.ang_lin_nmsprad) * omega_b + np.asarray(w.ang_quad_nms2prad2) * np.abs(omega_b) * omega_b)
    f_b = (1.0 - frac) * fa + frac * fw
    t_b = (1.0 - frac) * ta + frac * tw
    return rot_wb @ f_b, rot_wb @ t_b


def rotor_water_fraction(hub_z_w: np.ndarray, water_z: float) -> np.ndarray:
    """1 for a rotor whose hub is under the surface, else 0.

    The switch is sharp at the hub, evaluated once per control tick, so the controller (which
    sees rotor_in_water at the start of the tick) and the physics always agree on each rotor's
    medium. A blend over the disc would put the rotor at a density the controller cannot know,
    and a prop at air speed in half-density "water" saturates at full thrust for a tick.
    """
    return (hub_z_w < water_z).astype(float)


def rotor_density(water_fraction: np.ndarray) -> np.ndarray:
    return RHO_AIR_KGPM3 + water_fraction * (RHO_WATER_KGPM3 - RHO_AIR_KGPM3)


def rotor_speed_limits(p: VehicleParams, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-rotor (min, max) signed speed in the medium each rotor is in."""
    wmax = p.max_rotor_speed_air_radps * np.sqrt(RHO_AIR_KGPM3 / rho)
    reversible = p.reversible_in_water & (rho > 10.0 * RHO_AIR_KGPM3)
    return np.where(reversible, -wmax, 0.0), wmax


def motor_step(
    p: VehicleParams, w0: np.ndarray, w_cmd: np.ndarray, dt_s: float, spin_down_scale=1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Exact first-order motor response over dt (tau_up when speeding up in magnitude, tau_down
    when slowing). Returns the end speed and the interval mean of w|w| (what thrust sees).

    Spin-down is driven by the fluid's load torque on the prop, which scales with density, so
    tau_down is scaled by spin_down_scale = sqrt(rho_air / rho) per rotor (29x faster in water).
    """
    speeding_up = np.abs(w_cmd) > np.abs(w0)
    tau = np.where(speeding_up, p.motor_tau_up_s, p.motor_tau_down_s * spin_down_scale)
    e1 = np.exp(-dt_s / tau)
    a = w0 - w_cmd
    w1 = w_cmd + a * e1
    # mean of w(t)^2 for w = c + a e^{-t/tau} over [0, dt]
    k1 = tau / dt_s * (1.0 - e1)
    k2 = tau / (2.0 * dt_s) * (1.0 - e1 * e1)
    mean_sq = w_cmd * w_cmd + 2.0 * w_cmd * a * k1 + a * a * k2
    same_sign = (w0 * w_cmd) >= 0.0
    mid = w_cmd + a * np.exp(-dt_s / (2.0 * tau))
    signed = np.where(same_sign, np.sign(w_cmd + w0) * mean_sq, mid * np.abs(mid))
    return w1, signed


@dataclass
class OrnsteinUhlenbeck:
    """dx = -(x - mean)/tau dt + sigma sqrt(2/tau) dW, discretised exactly (stationary std sigma)."""

    mean: np.ndarray
    sigma: float
    tau_s: float
    state: np.ndarray

    @classmethod
    def create(cls, mean, sigma: float, tau_s: float) -> OrnsteinUhlenbeck:
        m = np.asarray(mean, dtype=float)
        return cls(mean=m, sigma=sigma, tau_s=tau_s, state=m.copy())

    def step(self, dt_s: float, rng: np.random.Generator) -> np.ndarray:
        e = math.exp(-dt_s / self.tau_s)
        noise = self.sigma * math.sqrt(1.0 - e * e)
        self.state = self.mean + (self.state - self.mean) * e + noise * rng.standard_normal(self.state.shape)
        return self.state


def terminal_velocity(lin: float, quad: float, force_n: float) -> float:
    """Speed where lin v + quad v^2 = F (the analytic answer the terminal-velocity test checks)."""
    if quad == 0.0:
        return force_n / lin
    return (-lin + math.sqrt(lin * lin + 4.0 * quad * force_n)) / (2.0 * quad)
