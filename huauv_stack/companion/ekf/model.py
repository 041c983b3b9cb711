"""The EKF's model, written once in CasADi; its Jacobians are derived here, not by hand.

State x (9), world ENU (z up), body FLU:
    x[0:3] position p (m), x[3:6] velocity v (m/s), x[6:9] accelerometer bias b (m/s^2, body).

Process (one IMU interval dt, the attitude R from the autopilot's AttitudeSample held over it):
    a  = R (I + [w_att]x) (f - b - w_acc) + (0, 0, -g)        world acceleration
    p' = p + v dt + a dt^2 / 2
    v' = v + a dt
    b' = b + w_bias
with f the accelerometer's specific force (reads +g up at rest), w_acc the accelerometer white
noise, w_bias the bias random-walk increment and w_att a small attitude error (rad, body). The
model is affine in x and in the noise, so its Jacobians F = df/dx and G = df/dw are exact.

Measurements (world ENU, water surface at z = water_z):
    position fix (air) and USBL fix (water):  h = p
    depth sensor (water):                     h = water_z - p_z   (positive down)
    barometer (air):                          h = p_z - water_z   (altitude over the surface)

Relative target (the observation's three target values) from position p, yaw psi and target t:
    distance      = |t - p|
    heading error = wrap(atan2(t_y - p_y, t_x - p_x) - psi)   wrapped to [-pi, pi]
    elevation     = atan2(t_z - p_z, hypot(t_x - p_x, t_y - p_y))
wrap(e) is written atan2(sin e, cos e): exact wrapping with derivative 1 everywhere.

Run `python -m huauv_stack.companion.ekf.model` to regenerate `_generated.py` (straight-line Python printed
from these expressions, see codegen.py), which is what the filter calls at run time.
"""

from __future__ import annotations

import pathlib

import casadi as ca

from huauv_stack.companion.ekf.codegen import module_source

NX = 9
NW = 9  # noise inputs: w_acc (3), w_bias (3), w_att (3)
GENERATED_PATH = pathlib.Path(__file__).with_name("_generated.py")


def skew(w):
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


def quat_to_rot(q):
    """Rotation matrix body -> world of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def process(x, f_b, q, dt, g, w):
    p, v, b = x[0:3], x[3:6], x[6:9]
    w_acc, w_bias, w_att = w[0:3], w[3:6], w[6:9]
    rot = quat_to_rot(q) @ (ca.SX.eye(3) + skew(w_att))
    a = rot @ (f_b - b - w_acc) + ca.vertcat(0, 0, -g)
    return ca.vertcat(p + v * dt + a * (dt * dt / 2), v + a * dt, b + w_bias)


def meas_position(x):
    return x[0:3]


def meas_depth(x, water_z):
    return water_z - x[2]


def meas_baro(x, water_z):
    return x[2] - water_z


def relative(p, yaw, target):
    d = target - p
    horiz = ca.sqrt(d[0] * d[0] + d[1] * d[1])
    dist = ca.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    e = ca.atan2(d[1], d[0]) - yaw
    heading = ca.atan2(ca.sin(e), ca.cos(e))
    elevation = ca.atan2(d[2], horiz)
    return ca.vertcat(dist, heading, elevation)


def yaw_of_quat(q):
    w, x, y, z = q[0], q[1], q[2], q[3]
    return ca.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def functions() -> list[tuple[ca.Function, str]]:
    """The CasADi Functions the filter uses, each with the docstring its printed form carries."""
    x = ca.SX.sym("x", NX)
    f_b = ca.SX.sym("f_b", 3)
    q = ca.SX.sym("q", 4)
    dt = ca.SX.sym("dt")
    g = ca.SX.sym("g")
    w = ca.SX.sym("w", NW)
    water_z = ca.SX.sym("water_z")
    w0 = ca.DM.zeros(NW)

    fx = process(x, f_b, q, dt, g, w)
    x_next = ca.substitute(fx, w, w0)
    F = ca.substitute(ca.jacobian(fx, x), w, w0)
    G = ca.substitute(ca.jacobian(fx, w), w, w0)
    out = [
        (
            ca.Function(
                "process",
                [x, f_b, q, dt, g],
                [x_next, F, G],
                ["x", "f_b", "q", "dt", "g"],
                ["x_next", "F", "G"],
            ),
            "IMU step: (x_next (9,), F = df/dx (9, 9), G = df/dw (9, 9)); noise w = (w_acc, "
            "w_bias, w_att).",
        )
    ]
    for name, h in (
        ("meas_position", meas_position(x)),
        ("meas_depth", meas_depth(x, water_z)),
        ("meas_baro", meas_baro(x, water_z)),
    ):
        args, arg_names = ([x], ["x"]) if name == "meas_position" else (
            [x, water_z],
            ["x", "water_z"],
        )
        fun = ca.Function(name, args, [h, ca.jacobian(h, x)], arg_names, ["h", "H"])
        out.append((fun, f"{name}: (h, H = dh/dx)."))

    p = ca.SX.sym("p", 3)
    yaw = ca.SX.sym("yaw")
    target = ca.SX.sym("target", 3)
    z = relative(p, yaw, target)
    out.append(
        (
            ca.Function(
                "relative",
                [p, yaw, target],
                [z, ca.jacobian(z, ca.vertcat(p, yaw))],
                ["p", "yaw", "target"],
                ["z", "J"],
            ),
            "Relative target: ((distance, heading error, elevation), J = dz/d(p, yaw) (3, 4)).",
        )
    )
    out.append(
        (
            ca.Function("yaw_of_quat", [q], [yaw_of_quat(q)], ["q"], ["yaw"]),
            "Yaw (rad, about world z, from world x) of a body -> world quaternion (w, x, y, z).",
        )
    )
    return out


def generate() -> str:
    return module_source(functions())


def main() -> None:
    GENERATED_PATH.write_text(generate())
    print(f"wrote {GENERATED_PATH}")


if __name__ == "__main__":
    main()
