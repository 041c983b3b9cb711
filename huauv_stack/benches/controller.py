"""`huauv bench controller`: microseconds per geometric-controller update, median of repeats.

- generated_c_us: the compiled CasADi C (ctypes), inputs written in place, from Python;
- casadi_function_us: the same function on CasADi's virtual machine (the fallback path the
  controller uses without a compiler: casadi.Function buffer evaluation);
- ratio: casadi_function_us / generated_c_us;
- casadi_call_us: a plain casadi.Function call with numpy arguments, for reference;
- update_c_us / update_casadi_us: GeometricController.update() as a control loop calls it
  (input validation, the kernel, the status), on each path;
- cpu_pct_at_1khz: update_c_us as a share of one core at a 1 kHz loop.
"""

from __future__ import annotations

import statistics
import time

import numpy as np


def _per_call_us(fn, n: int, repeats: int) -> float:
    fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        for _ in range(n):
            fn()
        samples.append((time.perf_counter_ns() - t0) / n / 1e3)
    return float(statistics.median(samples))


def run(quick: bool = False) -> dict:
    from controllers import dynamics as dyn
    from controllers.derivation import controller_functions
    from controllers.gains import ControllerGains, gain_vector
    from controllers.geometric import GeometricController
    from controllers.native import CasadiKernel, c_available, load_kernel
    from controllers.params import DEFAULT_VEHICLE
    from controllers.types import VehicleState, VelocitySetpoint

    n, repeats = (500, 5) if quick else (5000, 15)
    P = dyn.vehicle_vector(DEFAULT_VEHICLE)
    G = gain_vector(ControllerGains(), DEFAULT_VEHICLE.weight_n)
    yaw, tilt = 0.3, 0.05
    q = np.array([np.cos(yaw / 2), tilt, -tilt, np.sin(yaw / 2)])
    q /= np.linalg.norm(q)
    x = np.concatenate([[0.5, -0.2, 1.2], [0.2, 0.0, -0.1], q, [0.1, -0.2, 0.05], [0.0],
                        np.zeros(4)])
    sp = np.array([0.25, 0.0, -0.1, 2.0, 0.0, 0.2, 0.0, 0.01])
    mem = np.concatenate([[0.52, -0.2, 1.2], [0.2, 0.0, -0.1], [0.3, 0.0, 1.0], np.zeros(4)])

    def kernel_loop(k):
        for buf, val in zip(k.inputs, (x, sp, mem, G, P), strict=True):
            buf[:] = val
        xb = k.inputs[0]
        return lambda: (np.copyto(xb, x), k())

    out: dict = {"backend_available": "c" if c_available() else "casadi"}
    py = CasadiKernel("huauv_ctrl_step")
    out["casadi_function_us"] = _per_call_us(kernel_loop(py), n, repeats)
    if c_available():
        ck = load_kernel("huauv_ctrl_step", "c")
        out["generated_c_us"] = _per_call_us(kernel_loop(ck), n, repeats)
        out["ratio"] = out["casadi_function_us"] / out["generated_c_us"]
    else:
        out["generated_c_us"] = None
        out["ratio"] = None
    f = controller_functions()["huauv_ctrl_step"]
    out["casadi_call_us"] = _per_call_us(lambda: f(x, sp, mem, G, P), max(n // 20, 50), repeats)

    state = VehicleState(x[0:3].copy(), x[3:6].copy(), q, x[10:13].copy(), 0.0, (False,) * 4)
    setpoint = VelocitySetpoint(np.array([0.25, 0.0, -0.1]), yaw_rad=0.2)
    for backend in (["c"] if c_available() else []) + ["casadi"]:
        ctrl = GeometricController(backend=backend)
        out[f"update_{backend}_us"] = _per_call_us(
            lambda ctrl=ctrl: ctrl.update(state, setpoint, 0.001), n, repeats
        )
    best = out.get("update_c_us") or out["update_casadi_us"]
    out["cpu_pct_at_1khz"] = best * 1e3 / 1e6 * 100.0
    out["n_instructions"] = int(f.n_instructions())
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run()))
