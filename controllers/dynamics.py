"""CasADi symbolic model of the HUAUV, built from controllers.params (the one source of truth).

No vehicle number is written in this file: every constant enters through the vehicle parameter
vector `P`, which `vehicle_vector(VehicleParams)` packs from the dataclass and its methods
(`thrust_coeff(rho)`, `max_rotor_speed(rho)`, `min_rotor_speed(rho)`, `full_buoyancy_n`, ...).
Because `P` is an input of every function (and of the generated C), a different VehicleParams
needs no regeneration.

Frames: world ENU-like z up; body FLU; quaternion (w, x, y, z) body -> world.

Functions (all `casadi.Function`, SX, documented by their input/output names):

- `rotor_thrust_fn`  (w[4], wet[4], P) -> (thrust[4] N, reaction[4] N m)
    thrust_i = k_f(rho_i) w_i |w_i| along body +z at the hub; reaction about body z is
    -spin_i * km * thrust_i. rho_i is water when wet_i = 1, air when 0 (linear in between).
    This is the static (zero-inflow) thrust.
- `rotor_thrust_inflow_fn` (w[4], wet[4], v_axial[4], P) -> (thrust[4] N, reaction[4] N m)
    With the axial inflow V_a: thrust_i = k_f(rho_i) (w_i|w_i| - k_T |w_i| V_a,i), the linear
    K_T(J) of sim.medium.rotor_thrust (docs/physics.md, "Propellers"), times the astern ratio
    (prop_reverse_ratio) where the thrust is reversed, as in the sim.
- `allocation_matrix_fn` (P) -> (M[4x4])
    [T, tau_x, tau_y, tau_z] = M @ thrust. The rotor axes are parallel, so M depends on the
    geometry only, not on the medium: the medium enters through k_f(rho_i) and the limits.
- `rotor_limits_fn` (wet[4], P) -> (w_min[4], w_max[4], f_min[4], f_max[4])
    Per-rotor speed and thrust limits in the rotor's medium (reversible only in water).
- `medium_wrench_fn` (q[4], v[3], omega[3], s, v_medium[3], P) -> (force_w[3] N, torque_b[3] N m)
    Gravity, buoyancy s * B at the centre of buoyancy, linear + quadratic drag and angular
    damping blended (1 - s) air + s water, on the velocity relative to the medium in body axes.
- `state_derivative_fn` (x[13], w[4], wet[4], s, v_medium[3], P) -> (xdot[13])
    x = (p[3], v[3], q[4], omega[3]). Thrust with each rotor's axial inflow (rotor_thrust with
    rotor_axial_inflow of the velocity relative to the medium). Rigid body with added mass and
    added inertia scaled by the submerged fraction s: a_body = (m + s m_a)^-1 F_body,
    (J + s J_a) omega_dot = tau - omega x (J + s J_a) omega. Munk moment and added-mass
    Coriolis terms are neglected (slow vehicle); the motor lag is not in the state (the sim
    models it).

The same sub-expressions (`quat_to_rot`, `rotor_thrust`, `medium_wrench`, ...) are what the
controller derivation in `controllers.derivation` uses for its feed-forward.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from controllers.layout import Layout
from controllers.params import (
    DEFAULT_VEHICLE,
    GRAVITY_MPS2,
    RHO_AIR_KGPM3,
    RHO_WATER_KGPM3,
    VehicleParams,
)

# --- the vehicle parameter vector -------------------------------------------------------------

VEHICLE_LAYOUT = Layout(
    (
        ("mass_kg", 1),
        ("inertia_kgm2", 3),
        ("gravity_mps2", 1),
        ("rotor_pos_m", 12),  # rotor i at [3i:3i+3], body FLU
        ("rotor_spin", 4),
        ("moment_constant_m", 1),
        ("kf_air", 1),  # N/(rad/s)^2
        ("kf_water", 1),
        ("w_max_air", 1),  # rad/s
        ("w_max_water", 1),
        ("w_min_air", 1),  # signed; 0 in air (forward only)
        ("w_min_water", 1),  # signed; -w_max_water when reversible
        ("buoyancy_full_n", 1),  # buoyancy when fully submerged
        ("cob_height_m", 1),
        ("added_mass_kg", 3),  # body axes, fully submerged
        ("added_inertia_kgm2", 3),
        ("air_lin", 3),
        ("air_quad", 3),
        ("air_ang_lin", 3),
        ("air_ang_quad", 3),
        ("water_lin", 3),
        ("water_quad", 3),
        ("water_ang_lin", 3),
        ("water_ang_quad", 3),
        ("prop_k_thrust", 1),  # s/m: thrust k_f(rho) (w|w| - k |w| V_a), medium.rotor_thrust
        ("prop_reverse_ratio", 1),  # astern thrust / ahead at the same |w| (medium.rotor_thrust)
    )
)


def vehicle_vector(p: VehicleParams = DEFAULT_VEHICLE) -> np.ndarray:
    """Pack a VehicleParams (and its derived quantities) into the P vector."""
    vals = {
        "mass_kg": [p.mass_kg],
        "inertia_kgm2": list(p.inertia_kgm2),
        "gravity_mps2": [GRAVITY_MPS2],
        "rotor_pos_m": [c for r in p.rotor_positions_m() for c in r],
        "rotor_spin": [float(s) for s in p.rotor_spin],
        "moment_constant_m": [p.moment_constant_m],
        "kf_air": [p.thrust_coeff(RHO_AIR_KGPM3)],
        "kf_water": [p.thrust_coeff(RHO_WATER_KGPM3)],
        "w_max_air": [p.max_rotor_speed(RHO_AIR_KGPM3)],
        "w_max_water": [p.max_rotor_speed(RHO_WATER_KGPM3)],
        "w_min_air": [p.min_rotor_speed(RHO_AIR_KGPM3)],
        "w_min_water": [p.min_rotor_speed(RHO_WATER_KGPM3)],
        "buoyancy_full_n": [p.full_buoyancy_n],
        "cob_height_m": [p.cob_height_m],
        "added_mass_kg": list(p.added_mass_kg),
        "added_inertia_kgm2": list(p.added_inertia_kgm2),
        "air_lin": list(p.air_drag.lin_nspm),
        "air_quad": list(p.air_drag.quad_ns2pm2),
        "air_ang_lin": list(p.air_drag.ang_lin_nmsprad),
        "air_ang_quad": list(p.air_drag.ang_quad_nms2prad2),
        "water_lin": list(p.water_drag.lin_nspm),
        "water_quad": list(p.water_drag.quad_ns2pm2),
        "water_ang_lin": list(p.water_drag.ang_lin_nmsprad),
        "water_ang_quad": list(p.water_drag.ang_quad_nms2prad2),
        "prop_k_thrust": [p.prop_inflow_gains()[0]],
        "prop_reverse_ratio": [p.prop_reverse_ratio],
    }
    out = []
    for name, n in VEHICLE_LAYOUT.fields:
        v = vals[name]
        if len(v) != n:
            raise ValueError(f"vehicle field {name}: {len(v)} values, layout expects {n}")
        out.extend(float(x) for x in v)
    return np.asarray(out, dtype=float)


# --- symbolic building blocks (SX expressions) ------------------------------------------------


def vec3(a, b, c):
    return ca.vertcat(a, b, c)


def quat_to_rot(q):
    """Rotation matrix body -> world from a (w, x, y, z) quaternion (normalised here)."""
    q = q / ca.norm_2(q)
    w, x, y, z = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def quat_derivative(q, omega_b):
    """q_dot = 0.5 q (x) (0, omega_body)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    p, r_, s_ = omega_b[0], omega_b[1], omega_b[2]
    return 0.5 * ca.vertcat(
        -x * p - y * r_ - z * s_,
        w * p + y * s_ - z * r_,
        w * r_ - x * s_ + z * p,
        w * s_ + x * r_ - y * p,
    )


def vee(m):
    """so(3) -> R^3."""
    return vec3(m[2, 1], m[0, 2], m[1, 0])


def blend(s, a, b):
    """(1 - s) a + s b: air-to-water blend through the surface."""
    return (1 - s) * a + s * b


def rotor_medium(wet, P):
    """Per-rotor thrust coefficient and speed/thrust limits in each rotor's medium.

    wet in [0, 1] is the fraction of the disc in water; the density, hence k_f, is linear in it.
    The thrust limit is interpolated between the media (the params make it equal in both: the
    ESC limits torque), the speed limit follows as sqrt(f_max / k_f). Reversed thrust is allowed
    only on a rotor at least half in water (conservative against the params' rule).
    """
    V = VEHICLE_LAYOUT.unpack(P)
    kf = blend(wet, V["kf_air"], V["kf_water"])
    f_max = blend(wet, V["kf_air"] * V["w_max_air"] ** 2, V["kf_water"] * V["w_max_water"] ** 2)
    w_max = ca.sqrt(f_max / kf)
    f_min_water = V["kf_water"] * V["w_min_water"] * ca.fabs(V["w_min_water"])
    f_min_air = V["kf_air"] * V["w_min_air"] * ca.fabs(V["w_min_air"])
    f_min_ahead = ca.if_else(wet >= 0.5, ca.fmax(f_min_water, -f_max), ca.fmax(f_min_air, -f_max))
    w_min = -ca.sqrt(-f_min_ahead / kf)
    # run astern the prop gives prop_reverse_ratio of its ahead thrust at the same |w|
    return kf, w_min, w_max, V["prop_reverse_ratio"] * f_min_ahead, f_max


def rotor_thrust(w, wet, P, v_axial=None):
    """Per-rotor thrust k_f(rho) (w|w| - k_T |w| V_a) (the open-water K_T(J) = K_T0 (1 - J/J_T0)
    of sim.medium.rotor_thrust; V_a = 0 when not given) and its reaction about body z."""
    V = VEHICLE_LAYOUT.unpack(P)
    kf, _, _, _, _ = rotor_medium(wet, P)
    sq = w * ca.fabs(w)
    if v_axial is not None:
        sq = sq - V["prop_k_thrust"] * ca.fabs(w) * v_axial
    thrust = kf * sq * ca.if_else(w < 0, V["prop_reverse_ratio"], 1.0)
    reaction = -V["rotor_spin"] * V["moment_constant_m"] * thrust
    return thrust, reaction


def rotor_axial_inflow(R, v, omega, P):
    """Per-rotor inflow speed V_a along the rotor axis (body z): the body-z velocity plus
    omega x r at each hub (sim.medium.rotor_axial_inflow, with v relative to the medium)."""
    V = VEHICLE_LAYOUT.unpack(P)
    r = V["rotor_pos_m"]
    vz = ca.dot(R[:, 2], v)
    return ca.vertcat(*[vz + (omega[0] * r[3 * i + 1] - omega[1] * r[3 * i]) for i in range(4)])


def rotor_speed_for_thrust(f, wet, v_axial, P):
    """The signed rotor speed whose thrust with inflow (rotor_thrust) is f: the root of the
    quadratic k_f (w|w| - k_T |w| V_a) = f with sign(w) = sign(f) (f = 0: w = 0), in the form
    that does not cancel: with b = sign(f) k_T V_a and c = |f| / k_f, |w| = (b + sqrt(b^2 + 4c))/2
    for b >= 0 and 2c / (sqrt(b^2 + 4c) - b) for b < 0. At V_a = 0 it is sign(f) sqrt(|f|/k_f)."""
    V = VEHICLE_LAYOUT.unpack(P)
    kf, _, _, _, _ = rotor_medium(wet, P)
    s = ca.sign(f)
    b = s * V["prop_k_thrust"] * v_axial
    c = ca.fabs(f) / (kf * ca.if_else(f < 0, V["prop_reverse_ratio"], 1.0))
    root = ca.sqrt(b * b + 4 * c)
    mag = ca.if_else(b >= 0, 0.5 * (b + root), 2 * c / ca.fmax(root - b, 1e-300))
    return s * mag


def allocation_matrix(P):
    """[T, tau_x, tau_y, tau_z] = M @ f: thrust along +z at r_i gives tau = r_i x (0, 0, f)."""
    V = VEHICLE_LAYOUT.unpack(P)
    r = V["rotor_pos_m"]
    rows = []
    for i in range(4):
        x, y = r[3 * i], r[3 * i + 1]
        rows.append(ca.vertcat(1, y, -x, -V["rotor_spin"][i] * V["moment_constant_m"]))
    return ca.horzcat(*rows)


def drag_body(v_b, omega_b, s, P):
    """Drag force and damping torque in body axes (both oppose the motion), blended by s."""
    V = VEHICLE_LAYOUT.unpack(P)
    lin = blend(s, V["air_lin"], V["water_lin"])
    quad = blend(s, V["air_quad"], V["water_quad"])
    alin = blend(s, V["air_ang_lin"], V["water_ang_lin"])
    aquad = blend(s, V["air_ang_quad"], V["water_ang_quad"])
    f = -(lin * v_b + quad * ca.fabs(v_b) * v_b)
    t = -(alin * omega_b + aquad * ca.fabs(omega_b) * omega_b)
    return f, t


def buoyancy(R, s, P):
    """Buoyancy force (world) and its moment about the centre of mass (body)."""
    V = VEHICLE_LAYOUT.unpack(P)
    fb_w = vec3(0, 0, s * V["buoyancy_full_n"])
    r_cob = vec3(0, 0, V["cob_height_m"])
    tb_b = ca.cross(r_cob, R.T @ fb_w)
    return fb_w, tb_b


def medium_wrench(q, v, omega, s, v_medium, P):
    V = VEHICLE_LAYOUT.unpack(P)
    R = quat_to_rot(q)
    f_drag_b, t_drag_b = drag_body(R.T @ (v - v_medium), omega, s, P)
    fb_w, tb_b = buoyancy(R, s, P)
    gravity_w = vec3(0, 0, -V["mass_kg"] * V["gravity_mps2"])
    return gravity_w + fb_w + R @ f_drag_b, tb_b + t_drag_b


def effective_mass(s, P):
    """Rigid mass + s * added mass (body axes) and inertia + s * added inertia."""
    V = VEHICLE_LAYOUT.unpack(P)
    return V["mass_kg"] + s * V["added_mass_kg"], V["inertia_kgm2"] + s * V["added_inertia_kgm2"]


def state_derivative(x, w, wet, s, v_medium, P):
    p_, v, q, omega = x[0:3], x[3:6], x[6:10], x[10:13]
    del p_
    R = quat_to_rot(q)
    thrust, reaction = rotor_thrust(w, wet, P, rotor_axial_inflow(R, v - v_medium, omega, P))
    wrench = allocation_matrix(P) @ thrust
    f_rot_b = vec3(0, 0, wrench[0])
    t_rot_b = wrench[1:4]
    f_med_w, t_med_b = medium_wrench(q, v, omega, s, v_medium, P)
    m_eff, j_eff = effective_mass(s, P)
    a_b = (f_rot_b + R.T @ f_med_w) / m_eff
    alpha = (t_rot_b + t_med_b - ca.cross(omega, j_eff * omega)) / j_eff
    return ca.vertcat(v, R @ a_b, quat_derivative(q, omega), alpha)


# --- the documented casadi.Functions ----------------------------------------------------------


def _sym(name, n):
    return ca.SX.sym(name, n)


def build_model_functions() -> dict[str, ca.Function]:
    P = _sym("P", VEHICLE_LAYOUT.size)
    w = _sym("w", 4)
    wet = _sym("wet", 4)
    q = _sym("q", 4)
    v = _sym("v", 3)
    omega = _sym("omega", 3)
    s = _sym("s", 1)
    v_medium = _sym("v_medium", 3)
    x = _sym("x", 13)

    thrust, reaction = rotor_thrust(w, wet, P)
    v_ax = _sym("v_axial", 4)
    thrust_in, reaction_in = rotor_thrust(w, wet, P, v_ax)
    kf, w_min, w_max, f_min, f_max = rotor_medium(wet, P)
    f_med, t_med = medium_wrench(q, v, omega, s, v_medium, P)
    return {
        "rotor_thrust_fn": ca.Function(
            "rotor_thrust", [w, wet, P], [thrust, reaction],
            ["w", "wet", "P"], ["thrust", "reaction"],
        ),
        "rotor_thrust_inflow_fn": ca.Function(
            "rotor_thrust_inflow", [w, wet, v_ax, P], [thrust_in, reaction_in],
            ["w", "wet", "v_axial", "P"], ["thrust", "reaction"],
        ),
        "allocation_matrix_fn": ca.Function(
            "allocation_matrix", [P], [allocation_matrix(P)], ["P"], ["M"]
        ),
        "rotor_limits_fn": ca.Function(
            "rotor_limits", [wet, P], [w_min, w_max, f_min, f_max],
            ["wet", "P"], ["w_min", "w_max", "f_min", "f_max"],
        ),
        "medium_wrench_fn": ca.Function(
            "medium_wrench", [q, v, omega, s, v_medium, P], [f_med, t_med],
            ["q", "v", "omega", "s", "v_medium", "P"], ["force_w", "torque_b"],
        ),
        "state_derivative_fn": ca.Function(
            "state_derivative", [x, w, wet, s, v_medium, P],
            [state_derivative(x, w, wet, s, v_medium, P)],
            ["x", "w", "wet", "s", "v_medium", "P"], ["xdot"],
        ),
    }


_MODEL_CACHE: dict[str, ca.Function] = {}


def model_functions() -> dict[str, ca.Function]:
    """The model functions, built once per process."""
    if not _MODEL_CACHE:
        _MODEL_CACHE.update(build_model_functions())
    return _MODEL_CACHE
