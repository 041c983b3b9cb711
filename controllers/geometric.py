"""The geometric controller as a PX4-style pure class: validated inputs in, rotor speeds and a
status with a validity flag out. The control law itself is the CasADi derivation in
controllers.derivation, run as generated C (controllers.native) or as the casadi.Function.

    ctrl = GeometricController()
    cmd, status = ctrl.update(state, VelocitySetpoint(np.array([0.25, 0.0, 0.0])), 0.01)
    if not status.valid: ...  # status.reason says why; cmd is the last valid command

update() never raises on bad input: a NaN or out-of-range state, setpoint or time step gives
valid=False with a reason, the memory is left untouched, and the command returned is the last
valid one (zeros before the first). The caller (the module glue) owns the failsafe.

Setpoints: a NaN velocity component holds that axis (the reference stops and the position loop
holds it), as does 0. Yaw: an absolute target (`yaw_rad`, approached at the set's yaw-rate
limit), a rate (`yaw_rate_radps`, when yaw_rad is NaN), or neither (hold). A yaw *change* is an
absolute target relative to the current reference: `ctrl.yaw_change_setpoint(v, dyaw)`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers import dynamics as dyn
from controllers.derivation import DIAG_LAYOUT, MEMORY_LAYOUT, SETPOINT_LAYOUT, STATE_LAYOUT
from controllers.gains import ControllerGains, InputLimits, gain_vector
from controllers.native import load_kernel
from controllers.params import DEFAULT_VEHICLE, VehicleParams
from controllers.rotation import wrap_pi, yaw_of_quat
from controllers.types import RotorCommand, VehicleState, VelocitySetpoint

_D = DIAG_LAYOUT.slices()
_MEM = MEMORY_LAYOUT.slices()
_X = STATE_LAYOUT.slices()
_SP = SETPOINT_LAYOUT.slices()
_STATE_VECTORS = (
    ("position_m", _X["p"], 3), ("velocity_mps", _X["v"], 3), ("quat_wxyz", _X["q"], 4),
    ("angular_velocity_radps", _X["w"], 3),
)
assert [_X[k].start for k in ("s", "wet")] == [13, 14] and SETPOINT_LAYOUT.names() == [
    "v_sp[0]", "v_sp[1]", "v_sp[2]", "yaw_mode", "yaw_rate", "yaw", "reset", "dt"]


@dataclass(frozen=True)
class ControllerStatus:
    """What one update did. Vectors are read from the diagnostic vector on access."""

    valid: bool
    reason: str  # "" when valid
    backend: str  # "c" or "casadi"
    diag: np.ndarray  # DIAG_LAYOUT; NaN when invalid

    def _v(self, name):
        return self.diag[_D[name]].copy()

    def _s(self, name) -> float:
        return float(self.diag[_D[name].start])

    @property
    def medium(self) -> str:
        return "water" if self._s("water") > 0.5 else "air" if self.valid else "unknown"

    @property
    def force_des_n(self) -> np.ndarray:  # world, what the velocity/position loop asks
        return self._v("force_des")

    @property
    def force_lim_n(self) -> np.ndarray:  # world, after the tilt limit
        return self._v("force_lim")

    @property
    def thrust_n(self) -> float:  # collective asked of the allocation (signed)
        return self._s("thrust_cmd")

    @property
    def torque_nm(self) -> np.ndarray:  # body torque asked of the allocation
        return self._v("torque_cmd")

    @property
    def wrench_achieved(self) -> np.ndarray:  # (T, tau_x, tau_y, tau_z) of the rotor thrusts
        return self._v("wrench_ach")

    @property
    def rotor_thrust_n(self) -> np.ndarray:
        return self._v("rotor_f")

    @property
    def tilt_cmd_deg(self) -> float:
        return math.degrees(self._s("tilt_cmd"))

    @property
    def tilt_deg(self) -> float:
        return math.degrees(self._s("tilt"))

    @property
    def tilt_limited(self) -> bool:
        return self._s("tilt_limited") > 0.5

    @property
    def roll_pitch_scale(self) -> float:  # 1: roll/pitch torque allocated in full
        return self._s("rp_scale")

    @property
    def yaw_scale(self) -> float:  # 1: yaw torque allocated in full
        return self._s("yaw_scale")

    @property
    def thrust_saturated(self) -> bool:
        return self._s("thrust_sat") > 0.5

    @property
    def saturated(self) -> bool:
        return self.thrust_saturated or self.roll_pitch_scale < 1.0 or self.yaw_scale < 1.0

    @property
    def thrust_reversed(self) -> bool:
        return self._s("thrust_sign") < 0

    @property
    def position_ref_m(self) -> np.ndarray:
        return self._v("p_ref")

    @property
    def velocity_ref_mps(self) -> np.ndarray:
        return self._v("v_ref")

    @property
    def position_error_m(self) -> np.ndarray:
        return self._v("e_p")

    @property
    def velocity_error_mps(self) -> np.ndarray:
        return self._v("e_v")

    @property
    def attitude_error(self) -> np.ndarray:
        return self._v("e_R")

    @property
    def yaw_rad(self) -> float:
        return self._s("yaw")

    @property
    def yaw_ref_rad(self) -> float:
        return self._s("yaw_ref")


_NAN_DIAG = np.full(DIAG_LAYOUT.size, np.nan)
_NAN_DIAG.setflags(write=False)


def yaw_of(quat_wxyz) -> float:
    """Heading of a (w, x, y, z) body->world quaternion, as the controller measures it: the ZYX
    yaw (body x axis projected on the horizontal), controllers.rotation.yaw_of_quat."""
    return yaw_of_quat(quat_wxyz)


class GeometricController:
    """Lee-Leok-McClamroch SE(3) velocity controller with medium-aware gains."""

    def __init__(
        self,
        params: VehicleParams = DEFAULT_VEHICLE,
        gains: ControllerGains | None = None,
        limits: InputLimits | None = None,
        backend: str = "auto",
        lib_path=None,
    ):
        self.params = params
        self.gains = gains if gains is not None else ControllerGains.for_vehicle(params)
        self.limits = limits if limits is not None else InputLimits()
        if not isinstance(self.gains, ControllerGains) or not isinstance(self.limits, InputLimits):
            raise TypeError("gains must be ControllerGains and limits InputLimits")
        P = dyn.vehicle_vector(params)
        M = np.asarray(dyn.model_functions()["allocation_matrix_fn"](P))
        if abs(np.linalg.det(M)) < 1e-12 or not (np.linalg.inv(M)[:, 0] > 0).all():
            raise ValueError("rotor geometry: the allocation needs an invertible M with every "
                             "rotor sharing the collective")
        self._k = load_kernel("huauv_ctrl_step", backend, lib_path)
        self.backend = self._k.backend
        self._x, self._sp, self._mem, self._g, self._P = self._k.inputs
        self._w_out, self._mem_out, self._diag_out = self._k.outputs
        self._P[:] = P
        self._g[:] = gain_vector(self.gains, params.weight_n)
        lim = self.limits
        self._x_bound = np.concatenate([
            np.full(3, lim.max_abs_position_m), np.full(3, lim.max_speed_mps),
            np.full(4, 1.0 + lim.quat_norm_tol), np.full(3, lim.max_angular_rate_radps),
            np.ones(5),
        ])
        self._last_cmd = np.zeros(4)
        self._need_reset = True

    # --- public --------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the references: the next update starts from the state it is given."""
        self._need_reset = True
        self._last_cmd = np.zeros(4)

    def set_gains(self, gains: ControllerGains) -> None:
        if not isinstance(gains, ControllerGains):
            raise TypeError("gains must be ControllerGains")
        self.gains = gains
        self._g[:] = gain_vector(gains, self.params.weight_n)

    @property
    def yaw_reference_rad(self) -> float:
        return float(self._mem[_MEM["yaw_ref"].start])

    def yaw_base_rad(self, current_yaw_rad: float) -> float:
        """What a relative yaw is relative to: the yaw reference (the attitude target's heading,
        as ArduPilot's relative yaw in GUIDED), or current_yaw_rad before the first update."""
        return self.yaw_reference_rad if not self._need_reset else float(current_yaw_rad)

    def yaw_change_setpoint(
        self, velocity_mps, yaw_change_rad: float, current_yaw_rad: float = float("nan")
    ) -> VelocitySetpoint:
        """A setpoint whose absolute yaw is the current yaw reference plus a change (the
        navigation action's yaw change), to be reused until the next navigation step. The
        reference carries an unfinished turn over to the next step; before the first update
        (no reference yet) the change is added to current_yaw_rad (NaN: hold)."""
        yaw = wrap_pi(self.yaw_base_rad(current_yaw_rad) + float(yaw_change_rad))
        return VelocitySetpoint(np.asarray(velocity_mps, dtype=float), yaw_rad=yaw)

    def update(
        self, state: VehicleState, setpoint: VelocitySetpoint, dt_s: float
    ) -> tuple[RotorCommand, ControllerStatus]:
        try:
            reason = self._load(state, setpoint, dt_s)
        except Exception as exc:  # malformed objects: never crash the loop
            reason = f"malformed input: {type(exc).__name__}: {exc}"
        if reason:
            return self._invalid(reason)
        self._k()
        w, m = self._w_out, self._mem_out
        if not math.isfinite(float(w @ w) + float(m @ m)):  # any NaN/inf (or overflow)
            return self._invalid("non-finite controller output")
        self._mem[:] = m
        self._need_reset = False
        cmd = self._w_out.copy()
        self._last_cmd = cmd
        return RotorCommand(cmd), ControllerStatus(True, "", self.backend, self._diag_out.copy())

    # --- internals -----------------------------------------------------------------------
    def _invalid(self, reason: str):
        return (
            RotorCommand(self._last_cmd.copy()),
            ControllerStatus(False, reason, self.backend, _NAN_DIAG),
        )

    def _load(self, state: VehicleState, setpoint: VelocitySetpoint, dt_s: float) -> str:
        """Write the kernel inputs; return "" or the reason the inputs are refused.

        Written for speed (it runs at the control rate): plain float work where numpy would
        allocate, one vectorised range check of the whole state, reasons built only on refusal.
        """
        if type(state) is not VehicleState:
            return f"state is {type(state).__name__}, not VehicleState"
        if type(setpoint) is not VelocitySetpoint:
            return f"setpoint is {type(setpoint).__name__}, not VelocitySetpoint"
        x = self._x
        for name, sl, n in _STATE_VECTORS:
            a = np.asarray(getattr(state, name), dtype=float)
            if a.shape != (n,):
                return f"state.{name}: shape {a.shape}, expected ({n},)"
            x[sl] = a
        x[13] = float(state.submerged_fraction)
        frac = state.rotor_wet_fraction
        if frac is None:
            wet = state.rotor_in_water
            if len(wet) != 4:
                return f"state.rotor_in_water: {len(wet)} entries, expected 4"
            x[14:18] = [1.0 if b else 0.0 for b in wet]
        else:
            if len(frac) != 4:
                return f"state.rotor_wet_fraction: {len(frac)} entries, expected 4"
            x[14:18] = frac
            if not all(0.0 <= float(f) <= 1.0 for f in frac):
                return f"state.rotor_wet_fraction: {list(frac)} outside [0, 1]"
        if not (np.abs(x) <= self._x_bound).all() or not x[13] >= 0.0:
            return self._state_reason(x)
        q = x[6:10]
        qn = math.sqrt(float(q @ q))
        lim = self.limits
        if abs(qn - 1.0) > lim.quat_norm_tol:
            return f"state.quat_wxyz: norm {qn:.6g} is not 1 (tolerance {lim.quat_norm_tol})"

        v = np.asarray(setpoint.velocity_mps, dtype=float)
        if v.shape != (3,):
            return f"setpoint.velocity_mps: shape {v.shape}, expected (3,)"
        vs = v.tolist()
        vmax = lim.max_setpoint_speed_mps
        for k, c in enumerate(vs):
            if c != c:  # NaN: hold this axis
                vs[k] = 0.0
            elif math.isinf(c):
                return "setpoint.velocity_mps: infinite component (NaN means hold, inf is refused)"
            elif abs(c) > vmax:
                return f"setpoint.velocity_mps: {v.tolist()} exceeds {vmax} m/s per axis"
        yaw, rate = float(setpoint.yaw_rad), float(setpoint.yaw_rate_radps)
        if math.isinf(yaw) or math.isinf(rate):
            return "setpoint yaw: infinite (NaN means unset)"
        if yaw == yaw:
            if abs(yaw) > lim.max_abs_yaw_rad:
                return f"setpoint.yaw_rad: {yaw} beyond {lim.max_abs_yaw_rad} rad"
            mode, yaw_v, rate_v = 2.0, wrap_pi(yaw), 0.0
        elif rate == rate:
            if abs(rate) > lim.max_setpoint_yaw_rate_radps:
                return (f"setpoint.yaw_rate_radps: {rate} beyond "
                        f"{lim.max_setpoint_yaw_rate_radps} rad/s")
            mode, yaw_v, rate_v = 1.0, 0.0, rate
        else:
            mode, yaw_v, rate_v = 0.0, 0.0, 0.0
        dt = float(dt_s)
        if not (lim.min_dt_s <= dt <= lim.max_dt_s):  # also refuses NaN
            return f"dt_s: {dt} outside [{lim.min_dt_s}, {lim.max_dt_s}] s"
        self._sp[:] = (*vs, mode, rate_v, yaw_v, 1.0 if self._need_reset else 0.0, dt)
        return ""

    def _state_reason(self, x: np.ndarray) -> str:
        names = STATE_LAYOUT.names()
        for i, (val, bound) in enumerate(zip(x, self._x_bound, strict=True)):
            if not math.isfinite(val):
                return f"state.{names[i]}: {val} is not finite"
            if abs(val) > bound:
                return f"state.{names[i]}: {val} beyond {bound}"
        return f"state.submerged_fraction: {x[_X['s'].start]} outside [0, 1]"
