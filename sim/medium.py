"""Air/water medium physics, as pure numpy functions of the vehicle pose and velocity.

MuJoCo's fluid model has one global density and no buoyancy, so the sim applies these itself
each control tick (zero-order hold over the physics sub-steps):
- buoyancy from the submerged volume fraction of the hull, at the centre of the submerged volume
  (plus the ballast offset cob_height_m), hence a restoring moment;
- linear + quadratic drag and angular damping, blended by the submerged fraction, integrated
  implicitly over the tick (tick_wrench: no drag can reverse a velocity);
- added mass and inertia (body-frame diagonal tensor, scaled by the submerged fraction) with its
  Coriolis terms and the Munk moment, applied as the force that makes MuJoCo's rigid-body
  acceleration equal the Kirchhoff equations' (tick_wrench); momentum is conserved when the
  added mass grows on entry (entry_velocity);
- per-rotor thrust scaled by the density at each rotor, which varies smoothly with the rotor's
  depth (the ventilation curve of rotor_immersion), with the matching speed limits, the
  motor's asymmetric first-order lag scaled for the load, and the propeller's inflow (advance
  ratio) and astern loss in thrust and torque (rotor_thrust);
- an Ornstein-Uhlenbeck wind in air and an optional current in water.
Frames: world z up; body FLU. See docs/physics.md for the parameters and their sources.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.params import GRAVITY_MPS2, RHO_AIR_KGPM3, RHO_WATER_KGPM3, VehicleParams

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


# Thrust loss of a propeller near the free surface (ventilation and partial submergence):
# beta = 1 - 0.675 (1 - 0.769 h/R)^1.258 for h/R < 1.3, beta = 1 deeper (Minsaas, Thon and
# Kauczynski 1987, "Estimation of required thruster capacity for operation of offshore vessels
# under severe weather conditions", PRADS 87, the curve used for ventilation losses of thrusters
# in dynamic positioning); h is the depth of the propeller centre, R its radius. The curve is continued below
# h = 0 to its zero at h/R = -0.477 (our extension: the blades reach into the water as the
# surface is pulled up under the disc), so it is continuous from air to water.
VENT_A = 0.675
VENT_B = 0.769
VENT_C = 1.258


def rotor_immersion(hub_z_w: np.ndarray, water_z: float, radius_m: float) -> np.ndarray:
    """Per rotor, the fraction of the water thrust it develops at its depth, in [0, 1]:
    0 in air, 1 deeper than 1.3 radii, continuous in between (the ventilation curve above).
    The rotor's effective density is rho_air + beta (rho_water - rho_air); the controller reads
    the same beta in its state (VehicleState.rotor_wet_fraction)."""
    x = (water_z - hub_z_w) / radius_m
    base = np.maximum(1.0 - VENT_B * x, 0.0)
    # libm's pow per rotor (what the C kernel calls), not numpy's vector power
    powered = np.array([math.pow(float(b), VENT_C) for b in base])
    return np.clip(1.0 - VENT_A * powered, 0.0, 1.0)


def rotor_density(water_fraction: np.ndarray) -> np.ndarray:
    return RHO_AIR_KGPM3 + water_fraction * (RHO_WATER_KGPM3 - RHO_AIR_KGPM3)


def immersed_rotor_speed(w: np.ndarray, wet_old: np.ndarray, wet_new: np.ndarray) -> np.ndarray:
    """Rotor speeds after the immersion changed. The motor's torque (current) is the continuous
    quantity; the prop, whose inertia is small against the fluid's load, settles within a few ms
    at the speed where the load torque km k_f(rho) w^2 equals it: w' = w sqrt(rho_old / rho_new),
    so the thrust is continuous through the surface (and stays within the torque limit)."""
    rho_old, rho_new = rotor_density(wet_old), rotor_density(wet_new)
    return np.where(wet_new != wet_old, w * np.sqrt(rho_old / rho_new), w)


def rotor_speed_limits(p: VehicleParams, rho: np.ndarray, wet: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-rotor (min, max) signed speed at each rotor's effective density: the ESC's torque
    limit gives the same thrust limit at every density; reversed only at least half wet (the
    controller's rule, controllers.dynamics.rotor_medium)."""
    wmax = p.max_rotor_speed_air_radps * np.sqrt(RHO_AIR_KGPM3 / rho)
    reversible = p.reversible_in_water & (wet >= 0.5)
    return np.where(reversible, -wmax, 0.0), wmax


def motor_step(
    p: VehicleParams, w0: np.ndarray, w_cmd: np.ndarray, dt_s: float, load_scale=1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact first-order motor response over dt (tau_up when speeding up in magnitude, tau_down
    when slowing). Returns the end speed, the interval mean of w|w| and the interval mean of |w|
    (what thrust and its inflow term see).

    Both time constants are scaled for the load by load_scale = sqrt(rho_air / rho) per rotor
    (motor_load_scale): with the motor torque a function of the thrust fraction (the ESC limits
    torque) and the prop load k_m k_f(rho) w^2, the motor equation I dw/dt = Q_m - Q(w) in the
    scaled speed w sqrt(rho / rho_air) is the air one, sped up by sqrt(rho / rho_air): the same
    torque at a 29x smaller speed range (Yoerger et al. 1990; docs/physics.md, "Propellers").
    """
    speeding_up = np.abs(w_cmd) > np.abs(w0)
    tau = np.where(speeding_up, p.motor_tau_up_s, p.motor_tau_down_s) * load_scale
    # libm's exp per rotor (what the C kernel calls), not numpy's vector exp
    e1 = np.array([math.exp(-dt_s / t) for t in tau.tolist()])
    a = w0 - w_cmd
    w1 = w_cmd + a * e1
    # mean of w(t) and w(t)^2 for w = c + a e^{-t/tau} over [0, dt]
    k1 = tau / dt_s * (1.0 - e1)
    k2 = tau / (2.0 * dt_s) * (1.0 - e1 * e1)
    mean_sq = w_cmd * w_cmd + 2.0 * w_cmd * a * k1 + a * a * k2
    same_sign = (w0 * w_cmd) >= 0.0
    mid = w_cmd + a * np.array([math.exp(-dt_s / (2.0 * t)) for t in tau.tolist()])
    signed = np.where(same_sign, np.sign(w_cmd + w0) * mean_sq, mid * np.abs(mid))
    mean_abs = np.where(same_sign, np.abs(w_cmd + a * k1), np.abs(mid))
    return w1, signed, mean_abs


def motor_load_scale(rho: np.ndarray) -> np.ndarray:
    """Factor on both motor time constants at density rho: sqrt(rho_air / rho) (1/28.6 in water)."""
    return np.sqrt(RHO_AIR_KGPM3 / rho)


def rotor_axial_inflow(
    rot_wb: np.ndarray, vel_w: np.ndarray, omega_b: np.ndarray, wind_w: np.ndarray,
    current_w: np.ndarray, rotor_pos_b: np.ndarray, wet: np.ndarray,
) -> np.ndarray:
    """Per rotor, the inflow speed V_a along its axis (body z, the thrust direction): the hub's
    velocity relative to the medium, body z component, including omega x r; the medium's
    velocity is the wind's in air and the current's in water, blended by the rotor's wet
    fraction. Positive when the rotor moves the way it pushes (thrust falls)."""
    # body z of the relative velocity, written out in the C kernel's order (not BLAS's)
    r0, r1, r2 = float(rot_wb[0, 2]), float(rot_wb[1, 2]), float(rot_wb[2, 2])
    a = (vel_w - wind_w).tolist()
    c = (vel_w - current_w).tolist()
    vz_air = r0 * a[0] + r1 * a[1] + r2 * a[2]
    vz_wat = r0 * c[0] + r1 * c[1] + r2 * c[2]
    rot = omega_b[0] * rotor_pos_b[1] - omega_b[1] * rotor_pos_b[0]
    return (1.0 - wet) * vz_air + wet * vz_wat + rot


def rotor_thrust(
    p: VehicleParams, rho: np.ndarray, mean_sq_signed: np.ndarray, mean_abs: np.ndarray,
    v_axial: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Thrust (N) and the torque's thrust equivalent (N; reaction torque = moment constant x it)
    of each rotor with inflow, signed along body z:

        T = eta k_f(rho) (w|w| - k_T |w| V_a),   k_T = 2 pi / (D J_T0)

    i.e. rho n^2 D^4 K_T0 (1 - J/J_T0) with J = V_a / (n D) taken in the prop's own thrust
    direction (a prop run astern sees -V_a), and the same with k_Q = 2 pi / (D J_Q0) for the
    torque. eta = 1 ahead, prop_reverse_ratio astern (w < 0). At V_a = 0 it is the static
    k_f(rho) w|w| exactly."""
    k_t, k_q = p.prop_inflow_gains()
    kf = p.thrust_coeff_air_nps2 * (rho / RHO_AIR_KGPM3)
    eta = np.where(mean_sq_signed < 0.0, p.prop_reverse_ratio, 1.0)
    thrust = kf * (mean_sq_signed - k_t * v_axial * mean_abs) * eta
    torque_eq = kf * (mean_sq_signed - k_q * v_axial * mean_abs) * eta
    return thrust, torque_eq


def _theta_div(h: np.ndarray, D: np.ndarray) -> np.ndarray:
    """1 + theta h D with theta = max(1/2, 1 - 1/(h D)): trapezoidal (second order) while
    h D <= 2, more implicit beyond, so that drag alone never more than stops a velocity."""
    hd = h * D
    theta = np.maximum(0.5, 1.0 - 1.0 / np.maximum(hd, 1e-300))
    return 1.0 + theta * hd


def tick_wrench(
    p: VehicleParams, frac: float, rot_wb: np.ndarray, vel_w: np.ndarray, omega_b: np.ndarray,
    wind_w: np.ndarray, current_w: np.ndarray, thrust_n: np.ndarray, rotor_pos_b: np.ndarray,
    f_buoy_w: np.ndarray, t_buoy_w: np.ndarray, dt_s: float, torque_eq_n: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The force and torque (world, about the CoM) to put in xfrc_applied for one tick, so that
    MuJoCo's rigid body (mass m, inertia J, gravity, the thrust actuators) accelerates as

        (m + s A) alpha = F - s [omega x (A v_r) - A (omega x v_r)]            (linear)
        (J + s Ja) omega_dot = tau - omega x ((J + s Ja) omega) - s v_r x (A v_r)   (angular)

    with alpha the world acceleration in body axes, v_r the velocity relative to the water in
    body axes, A / Ja the full-submersion added mass / inertia (diagonal, body axes), s the
    submerged fraction, F / tau every applied force in body axes (gravity, buoyancy, thrust,
    drag). These are Kirchhoff's equations for a body in an ideal fluid (Fossen 2011 eq. 6.41 to
    6.45); the last angular term is the Munk moment.

    Drag (blended, linear + quadratic, per body axis) is integrated implicitly with the rest of
    the right-hand side: per axis alpha_k = (G_k + F_d,k) / (M_k (1 + theta h_k D_k)), with
    h_k = dt / M_k and D_k = dF_d,k/dv, so terminal velocities are exact and no drag reverses a
    velocity within the tick, whatever the speed.

    The rotors' reaction torque about body z is -spin k_m torque_eq_n (rotor_thrust: with
    inflow K_Q falls more slowly than K_T); MuJoCo's actuator gear adds -spin k_m thrust_n, and
    the difference goes into xfrc_applied. torque_eq_n = None: equal to thrust_n (static).
    """
    a, w = p.air_drag, p.water_drag
    R = rot_wb
    m = p.mass_kg
    J = np.asarray(p.inertia_kgm2)
    Am = frac * np.asarray(p.added_mass_kg)
    Aj = frac * np.asarray(p.added_inertia_kgm2)
    Mt = m + Am
    Mr = J + Aj
    va = R.T @ (vel_w - wind_w)
    vr = R.T @ (vel_w - current_w)
    om = omega_b
    one_m = 1.0 - frac
    # drag and its slope, blended
    fd = one_m * -(np.asarray(a.lin_nspm) * va + np.asarray(a.quad_ns2pm2) * np.abs(va) * va) \
        + frac * -(np.asarray(w.lin_nspm) * vr + np.asarray(w.quad_ns2pm2) * np.abs(vr) * vr)
    Df = one_m * (np.asarray(a.lin_nspm) + 2.0 * np.asarray(a.quad_ns2pm2) * np.abs(va)) \
        + frac * (np.asarray(w.lin_nspm) + 2.0 * np.asarray(w.quad_ns2pm2) * np.abs(vr))
    td = one_m * -(np.asarray(a.ang_lin_nmsprad) * om + np.asarray(a.ang_quad_nms2prad2) * np.abs(om) * om) \
        + frac * -(np.asarray(w.ang_lin_nmsprad) * om + np.asarray(w.ang_quad_nms2prad2) * np.abs(om) * om)
    Dt = one_m * (np.asarray(a.ang_lin_nmsprad) + 2.0 * np.asarray(a.ang_quad_nms2prad2) * np.abs(om)) \
        + frac * (np.asarray(w.ang_lin_nmsprad) + 2.0 * np.asarray(w.ang_quad_nms2prad2) * np.abs(om))
    # thrust and its moments (body): rotor i at r_i pushes T_i along +z, reaction -spin km T_i
    T = np.asarray(thrust_n)
    spin = np.asarray(p.rotor_spin, dtype=float)
    f_thr = np.array([0.0, 0.0, T.sum()])
    t_thr = np.array([
        (rotor_pos_b[1] * T).sum(), -(rotor_pos_b[0] * T).sum(), (-spin * p.moment_constant_m * T).sum(),
    ])
    t_rot = t_thr
    if torque_eq_n is not None:
        t_rot = t_thr.copy()
        t_rot[2] = (-spin * p.moment_constant_m * np.asarray(torque_eq_n)).sum()
    g_w = np.array([0.0, 0.0, -m * GRAVITY_MPS2])
    # the non-drag right-hand sides
    Avr = Am * vr
    G = R.T @ (g_w + f_buoy_w) + f_thr - (np.cross(om, Avr) - Am * np.cross(om, vr))
    Mw = Mr * om
    H = R.T @ t_buoy_w + t_rot - np.cross(om, Mw) - np.cross(vr, Avr)
    alpha = (G + fd) / (Mt * _theta_div(dt_s / Mt, Df))
    omega_dot = (H + td) / (Mr * _theta_div(dt_s / Mr, Dt))
    # what MuJoCo adds by itself: gravity and the thrust actuators; and J w_dot + w x J w = tau
    force_w = m * (R @ alpha) - g_w - R @ f_thr
    torque_b = J * omega_dot + np.cross(om, J * om) - t_thr
    return force_w, R @ torque_b


def entry_velocity(
    p: VehicleParams, frac_old: float, frac_new: float, rot_wb: np.ndarray, vel_w: np.ndarray,
    omega_b: np.ndarray, current_w: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Velocities after the added mass grows from frac_old to frac_new (momentum of body and
    entrained water conserved per body axis: v_r' = v_r (M + s_old A) / (M + s_new A)). When it
    shrinks the velocity is kept (the water's momentum stays in the wake), so the crossing
    never creates kinetic energy."""
    if not frac_new > frac_old:
        return vel_w, omega_b
    A = np.asarray(p.added_mass_kg)
    Ja = np.asarray(p.added_inertia_kgm2)
    J = np.asarray(p.inertia_kgm2)
    m = p.mass_kg
    vr = rot_wb.T @ (vel_w - current_w)
    vr = vr * ((m + frac_old * A) / (m + frac_new * A))
    om = omega_b * ((J + frac_old * Ja) / (J + frac_new * Ja))
    return current_w + rot_wb @ vr, om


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
