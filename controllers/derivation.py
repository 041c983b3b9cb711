"""Derivation of the controller in CasADi: the source of the generated C.

Two functions, both SX (straight-line code, no branches that depend on data except ternaries):

`huauv_ctrl_step(x[18], sp[8], mem[13], gains[G], P[V]) -> (w[4], mem_next[13], diag[D])`
    One control update. It holds all the controller's memory in `mem` (so the C is stateless
    and the Python class only carries a vector), in this order:

    1. Reset: where sp.reset = 1 the memory is initialised from the state (reference at the
       current position, velocity and yaw; medium from the submerged fraction; no integral).
    2. Medium mode with hysteresis on the submerged fraction s: water when s rises above
       `enter`, air again when it falls below `exit`. The mode picks the gain set.
    3. Velocity reference: a first-order model v_ref' = (v_sp - v_ref) / tau (exact discrete
       step), a_ref its derivative, p_ref its integral. A zero (or NaN, mapped to zero by the
       caller) velocity axis therefore stops the reference and the position loop holds it. The
       position error is clamped to a leash; beyond it the reference is dragged along. After a
       tilt-limited step the horizontal reference velocity restarts from the vehicle's
       (anti-windup: no surge when the limit releases).
    4. Lee et al. (2010) force: F = -k_x e_p - k_v e_v - int(k_i e_p) + feed-forward, with
       feed-forward m g e3 (gravity) - s B e3 (buoyancy of the submerged fraction) + drag at the
       reference velocity in the blended medium + (m + s m_added) a_ref in body axes.
    5. Thrust axis with vertical priority: the vertical force is kept, the horizontal force is
       cut to |F_z| tan(tilt_max). In air the vertical force has a floor (forward-only rotors).
       In water the thrust is reversible: its sign follows F_z with a hysteresis band, the axis
       is b3_d = sign * F / |F| (so it always points up), and below `tilt_ramp` newtons of
       vertical force the tilt authority ramps to zero so that b3_d is continuous where the
       thrust changes sign.
    6. Desired attitude from b3_d and the yaw reference (hold, rate, or absolute target with a
       rate limit; yaw leash): R_d = Rz(psi) Ry(theta) Rx(phi), the attitude whose thrust axis
       is b3_d and whose ZYX yaw is psi, so the heading commanded is the heading measured
       (controllers.rotation.yaw_of_quat); no singularity for any tilt short of 90 deg to the
       side (a forward lean to 85 deg, the water cruise, is regular).
    7. Lee attitude law: e_R = vee(R_d^T R - R^T R_d) / 2, e_w = w - R^T e3 psi_dot_ref,
       tau = -k_R e_R - k_w e_w + w x J_eff w - (buoyancy moment) - (angular damping at the
       reference rate), collective T = F . b3. Heading is the ZYX yaw, atan2(R10, R00), the
       same as controllers.rotation.yaw_of_quat.
    8. Allocation (below) to signed rotor speeds with each rotor's medium.

`huauv_allocate(T, tau[3], wet[4], v_axial[4], P)`
`    -> (w[4], f[4], wrench[4], rp_scale, yaw_scale, thrust_sat)`
    Thrust and torques to rotor speeds through M^-1 (M = dynamics.allocation_matrix), with
    per-rotor thrust bounds [f_min_i, f_max_i] of the medium each rotor is in and of its axial
    inflow v_axial_i (the thrust at the speed limits with inflow, dynamics.rotor_thrust, within
    the static bounds). Priorities, highest first: roll/pitch torque > collective thrust > yaw
    torque.
      a. roll/pitch: the largest scale alpha in [0, 1] of the roll/pitch part for which some
         collective fits all rotor bounds (closed form over rotor pairs);
      b. thrust: the demanded collective clamped to the range that keeps those rotors in
         bounds (thrust is changed only when roll/pitch would otherwise not fit);
      c. yaw: the largest scale beta in [0, 1] of the yaw part that keeps every rotor in
         bounds with the thrust of b: yaw gives way first ("thrust priority over yaw").
    Then w_i is the rotor speed whose thrust with inflow, k_f(rho_i) (w|w| - k_T |w| V_a,i)
    (the propeller model of sim.medium.rotor_thrust, K_T linear in the advance ratio), is f_i:
    the root of that quadratic (dynamics.rotor_speed_for_thrust; sign(f_i) sqrt(|f_i| / k_f)
    at V_a = 0), clamped to the rotor's speed limits. In ctrl_step V_a,i is the body-z
    component of the reference velocity plus omega x r_i at the hub with the measured rates.
    Where f_i < 0 the prop runs astern and gives prop_reverse_ratio (65 %) of the ahead thrust
    at the same |w|, as in the sim: the quadratic is solved with that k_f.
"""

from __future__ import annotations

import casadi as ca

from controllers import dynamics as dyn
from controllers.gains import GAIN_LAYOUT
from controllers.layout import Layout

STATE_LAYOUT = Layout(
    (("p", 3), ("v", 3), ("q", 4), ("w", 3), ("s", 1), ("wet", 4))
)
# yaw_mode: 0 hold the yaw reference, 1 yaw-rate setpoint, 2 absolute yaw target.
SETPOINT_LAYOUT = Layout(
    (("v_sp", 3), ("yaw_mode", 1), ("yaw_rate", 1), ("yaw", 1), ("reset", 1), ("dt", 1))
)
MEMORY_LAYOUT = Layout(
    (
        ("p_ref", 3), ("v_ref", 3), ("yaw_ref", 1), ("water", 1), ("thrust_sign", 1), ("i_f", 3),
        ("h_sat", 1),
    )
)
DIAG_LAYOUT = Layout(
    (
        ("force_des", 3),  # world force the loops ask for, N
        ("force_lim", 3),  # after the tilt limit (vertical priority), N
        ("thrust_cmd", 1),  # collective asked of the allocation, N
        ("torque_cmd", 3),  # body torque asked of the allocation, N m
        ("wrench_ach", 4),  # (T, tau) the allocated rotor thrusts give
        ("e_R", 3),
        ("e_w", 3),
        ("e_p", 3),
        ("e_v", 3),
        ("tilt_cmd", 1),  # rad, of b3_d
        ("tilt", 1),  # rad, of b3
        ("tilt_limited", 1),
        ("rp_scale", 1),
        ("yaw_scale", 1),
        ("thrust_sat", 1),
        ("water", 1),
        ("thrust_sign", 1),
        ("yaw", 1),
        ("yaw_ref", 1),
        ("yaw_rate_ff", 1),
        ("a_ref", 3),
        ("p_ref", 3),
        ("v_ref", 3),
        ("rotor_f", 4),
    )
)

_EPS = 1e-9
_BIG = 1e9


def _clamp(x, lo, hi):
    return ca.fmin(ca.fmax(x, lo), hi)


def _wrap(a):
    return ca.atan2(ca.sin(a), ca.cos(a))


def allocate(T, tau, wet, v_axial, P):
    """Symbolic allocation; see the module docstring."""
    kf, w_min, w_max, f_min0, f_max0 = dyn.rotor_medium(wet, P)
    # the thrust bounds with inflow: T(w_max, V_a) and T(w_min, V_a) (k_f w_max^2 = f_max0),
    # kept on their side of zero (zero thrust is always there, at w = 0) and within the static
    # bounds (the ESC's limit: inflow that helps is not used to exceed the static thrust)
    k = dyn.VEHICLE_LAYOUT.unpack(P)["prop_k_thrust"]
    f_max = _clamp(f_max0 - kf * k * w_max * v_axial, 0, f_max0)
    eta = dyn.VEHICLE_LAYOUT.unpack(P)["prop_reverse_ratio"]  # f_min0 is astern: eta k_f w_min^2
    f_min = _clamp(f_min0 - eta * kf * k * ca.fabs(w_min) * v_axial, f_min0, 0)
    Minv = ca.inv(dyn.allocation_matrix(P))
    c = Minv[:, 0]  # per-rotor share of the collective
    r = Minv[:, 1:3] @ tau[0:2]  # roll/pitch part
    y = Minv[:, 3] * tau[2]  # yaw part

    # a. roll/pitch scale: alpha (rho_j - rho_i) <= hi_j / c_j - lo_i / c_i for all pairs.
    rho = r / c
    alpha = ca.SX(1.0)
    for i in range(4):
        for j in range(4):
            if i == j:
                continue
            d = rho[j] - rho[i]
            num = f_max[j] / c[j] - f_min[i] / c[i]
            alpha = ca.fmin(alpha, ca.if_else(d > _EPS, num / ca.fmax(d, _EPS), _BIG))
    alpha = _clamp(alpha, 0.0, 1.0)

    # b. collective within what the scaled roll/pitch leaves.
    t_lo = -_BIG
    t_hi = _BIG
    for i in range(4):
        t_lo = ca.fmax(t_lo, (f_min[i] - alpha * r[i]) / c[i])
        t_hi = ca.fmin(t_hi, (f_max[i] - alpha * r[i]) / c[i])
    T_ok = ca.fmin(ca.fmax(T, t_lo), t_hi)
    f0 = T_ok * c + alpha * r

    # c. yaw scale with the thrust fixed.
    beta = ca.SX(1.0)
    for i in range(4):
        up = (f_max[i] - f0[i]) / ca.fmax(y[i], _EPS)
        dn = (f_min[i] - f0[i]) / ca.fmin(y[i], -_EPS)
        beta = ca.fmin(beta, ca.if_else(y[i] > _EPS, up, ca.if_else(y[i] < -_EPS, dn, _BIG)))
    beta = _clamp(beta, 0.0, 1.0)
    f = _clamp(f0 + beta * y, f_min, f_max)

    w = dyn.rotor_speed_for_thrust(f, wet, v_axial, P)
    w = _clamp(w, w_min, w_max)
    thrust, _ = dyn.rotor_thrust(w, wet, P, v_axial)
    wrench = dyn.allocation_matrix(P) @ thrust
    thrust_sat = ca.if_else(ca.fabs(T_ok - T) > 1e-9 * (1 + ca.fabs(T)), 1, 0)
    return w, thrust, wrench, alpha, beta, thrust_sat


def _select(water, G, name):
    return ca.if_else(water > 0.5, G[f"water_{name}"], G[f"air_{name}"])


def ctrl_step(x, sp, mem, g, P):
    X = STATE_LAYOUT.unpack(x)
    S = SETPOINT_LAYOUT.unpack(sp)
    M = MEMORY_LAYOUT.unpack(mem)
    G = GAIN_LAYOUT.unpack(g)
    V = dyn.VEHICLE_LAYOUT.unpack(P)
    p, v, q, w, s, wet = X["p"], X["v"], X["q"], X["w"], X["s"], X["wet"]
    dt = S["dt"]
    R = dyn.quat_to_rot(q)
    b3 = R[:, 2]
    yaw = ca.atan2(R[1, 0], R[0, 0])  # ZYX yaw (body x axis), as controllers.rotation

    # 1. reset
    reset = S["reset"] > 0.5
    mid = 0.5 * (G["enter"] + G["exit"])
    p_ref0 = ca.if_else(reset, p, M["p_ref"])
    v_ref0 = ca.if_else(reset, v, M["v_ref"])
    yaw_ref0 = ca.if_else(reset, yaw, M["yaw_ref"])
    water0 = ca.if_else(reset, ca.if_else(s > mid, 1, 0), M["water"])
    sign0 = ca.if_else(reset, 1, M["thrust_sign"])
    i0 = ca.if_else(reset, ca.DM.zeros(3), M["i_f"])
    # Anti-windup: after a tilt-limited step the horizontal reference velocity restarts from
    # the vehicle's, so the reference does not run ahead of what the vehicle can do (and the
    # drag feed-forward is that of the speed actually reached).
    h_sat = ca.logic_and(M["h_sat"] > 0.5, ca.logic_not(reset))
    v_ref0 = ca.vertcat(ca.if_else(h_sat, v[0:2], v_ref0[0:2]), v_ref0[2])

    # 2. medium with hysteresis
    water = ca.if_else(water0 > 0.5, ca.if_else(s > G["exit"], 1, 0), ca.if_else(s > G["enter"], 1, 0))
    kx, kv, ki = _select(water, G, "kx"), _select(water, G, "kv"), _select(water, G, "ki")
    kR, kw = _select(water, G, "kR"), _select(water, G, "kw")
    tan_tilt, tau_v = _select(water, G, "tan_tilt"), _select(water, G, "tau_v")
    tilt_ramp, yaw_rate_max = _select(water, G, "tilt_ramp"), _select(water, G, "yaw_rate_max")

    # 3. velocity reference and leash
    a = 1 - ca.exp(-dt / tau_v)
    v_ref = v_ref0 + a * (S["v_sp"] - v_ref0)
    a_ref = (S["v_sp"] - v_ref) / tau_v
    p_ref = p_ref0 + 0.5 * dt * (v_ref0 + v_ref)
    e_p = _clamp(p - p_ref, -G["leash"], G["leash"])
    p_ref = p - e_p
    e_v = v - v_ref
    # Integral kept as a force (so a gain change does not step it), clamped, and restarted
    # from zero when the medium switches: the feed-forward carries the new medium's physics.
    switched = ca.fabs(water - water0) > 0.5
    i_f = ca.if_else(switched, ca.DM.zeros(3), _clamp(i0 - ki * e_p * dt, -G["i_limit"], G["i_limit"]))

    # 4. force with feed-forward
    m_eff, j_eff = dyn.effective_mass(s, P)
    f_acc = R @ (m_eff * (R.T @ a_ref))
    f_drag_b, _ = dyn.drag_body(R.T @ v_ref, ca.DM.zeros(3), s, P)
    f_buoy, t_buoy = dyn.buoyancy(R, s, P)
    f_grav = dyn.vec3(0, 0, V["mass_kg"] * V["gravity_mps2"])
    F = -kx * e_p - kv * e_v + i_f + f_acc - R @ f_drag_b + f_grav - f_buoy

    # 5. thrust axis, vertical priority
    sign = ca.if_else(
        water > 0.5, ca.if_else(sign0 * F[2] < -G["rev_hyst"], -sign0, sign0), 1
    )
    floor = ca.if_else(water > 0.5, 0, G["thrust_floor_n"])
    fz = ca.fmax(sign * F[2], floor)
    ramp = ca.if_else(tilt_ramp > _EPS, ca.fmin(1, fz / ca.fmax(tilt_ramp, _EPS)), 1)
    h_max = fz * tan_tilt * ramp
    nh = ca.sqrt(F[0] * F[0] + F[1] * F[1])
    scale = ca.if_else(nh > h_max, h_max / ca.fmax(nh, _EPS), 1)
    tilt_limited = ca.if_else(nh > h_max + 1e-9, 1, 0)
    fh = scale * F[0:2]
    F_lim = ca.vertcat(fh, sign * fz)
    b3d_raw = ca.vertcat(sign * fh, fz + _EPS)
    b3d = b3d_raw / ca.norm_2(b3d_raw)

    # 6. yaw reference and desired attitude
    mode = S["yaw_mode"]
    r_cmd = _clamp(S["yaw_rate"], -yaw_rate_max, yaw_rate_max)
    step_abs = _clamp(_wrap(S["yaw"] - yaw_ref0), -yaw_rate_max * dt, yaw_rate_max * dt)
    step = ca.if_else(mode > 1.5, step_abs, ca.if_else(mode > 0.5, r_cmd * dt, 0))
    yaw_rate_ff = step / dt
    yaw_ref = _wrap(yaw_ref0 + step)
    e_yaw = _clamp(_wrap(yaw - yaw_ref), -G["yaw_leash"], G["yaw_leash"])
    yaw_ref = _wrap(yaw - e_yaw)
    # R_d = Rz(yaw_ref) Ry(theta) Rx(phi) with R_d e3 = b3d: its ZYX yaw is exactly yaw_ref
    # (the heading the controller measures), for any tilt short of 90 deg sideways.
    cy, sy = ca.cos(yaw_ref), ca.sin(yaw_ref)
    bx = cy * b3d[0] + sy * b3d[1]  # b3d in the heading frame
    by = -sy * b3d[0] + cy * b3d[1]
    bz = b3d[2]
    cphi = ca.sqrt(bx * bx + bz * bz) + _EPS
    sphi = -by
    cth, sth = bz / cphi, bx / cphi
    b1h = dyn.vec3(cth, 0, -sth)
    b2h = dyn.vec3(sth * sphi, cphi, cth * sphi)
    Rz = ca.vertcat(ca.horzcat(cy, -sy, 0), ca.horzcat(sy, cy, 0), ca.horzcat(0, 0, 1))
    Rd = ca.horzcat(Rz @ b1h, Rz @ b2h, b3d)

    # 7. attitude law
    e_R = 0.5 * dyn.vee(Rd.T @ R - R.T @ Rd)
    w_ref = R.T @ dyn.vec3(0, 0, yaw_rate_ff)
    e_w = w - w_ref
    # angular damping of the medium at the reference rate, fed forward as the drag is for the
    # velocity (in water it is what a steady turn has to overcome)
    _, t_damp_ref = dyn.drag_body(ca.DM.zeros(3), w_ref, s, P)
    tau = -kR * e_R - kw * e_w + ca.cross(w, j_eff * w) - t_buoy - t_damp_ref
    T = ca.dot(F_lim, b3)

    # 8. allocation, with each rotor's axial inflow at the reference velocity (fed forward as
    # the drag is: the thrust lost to inflow at the commanded speed is made up, while a
    # departure from it keeps the propeller's own damping; the controller knows no wind or
    # current, so inverting at the measured velocity would cancel that damping and leave the
    # gusts' forcing) and the measured body rates (omega x r at each hub)
    v_axial = dyn.rotor_axial_inflow(R, v_ref, w, P)
    w_cmd, f_rot, wrench, alpha, beta, thrust_sat = allocate(T, tau, wet, v_axial, P)

    mem_next = ca.vertcat(p_ref, v_ref, yaw_ref, water, sign, i_f, tilt_limited)
    tilt_cmd = ca.acos(_clamp(b3d[2], -1, 1))
    tilt = ca.acos(_clamp(b3[2], -1, 1))
    diag = ca.vertcat(
        F, F_lim, T, tau, wrench, e_R, e_w, e_p, e_v, tilt_cmd, tilt, tilt_limited,
        alpha, beta, thrust_sat, water, sign, yaw, yaw_ref, yaw_rate_ff, a_ref, p_ref, v_ref,
        f_rot,
    )
    assert diag.shape[0] == DIAG_LAYOUT.size
    assert mem_next.shape[0] == MEMORY_LAYOUT.size
    return w_cmd, mem_next, diag


def build_controller_functions() -> dict[str, ca.Function]:
    x = ca.SX.sym("x", STATE_LAYOUT.size)
    sp = ca.SX.sym("sp", SETPOINT_LAYOUT.size)
    mem = ca.SX.sym("mem", MEMORY_LAYOUT.size)
    g = ca.SX.sym("gains", GAIN_LAYOUT.size)
    P = ca.SX.sym("P", dyn.VEHICLE_LAYOUT.size)
    w_cmd, mem_next, diag = ctrl_step(x, sp, mem, g, P)
    step = ca.Function(
        "huauv_ctrl_step", [x, sp, mem, g, P], [w_cmd, mem_next, diag],
        ["x", "sp", "mem", "gains", "P"], ["w", "mem_next", "diag"],
    )
    T = ca.SX.sym("T")
    tau = ca.SX.sym("tau", 3)
    wet = ca.SX.sym("wet", 4)
    v_axial = ca.SX.sym("v_axial", 4)
    outs = allocate(T, tau, wet, v_axial, P)
    alloc = ca.Function(
        "huauv_allocate", [T, tau, wet, v_axial, P], list(outs),
        ["T", "tau", "wet", "v_axial", "P"], ["w", "f", "wrench", "rp_scale", "yaw_scale", "thrust_sat"],
    )
    return {"huauv_ctrl_step": step, "huauv_allocate": alloc}


_CACHE: dict[str, ca.Function] = {}


def controller_functions() -> dict[str, ca.Function]:
    """The controller functions, built once per process."""
    if not _CACHE:
        _CACHE.update(build_controller_functions())
    return _CACHE
