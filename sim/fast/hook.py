"""An inner-loop hook the fast kernel can run in C: a GeometricController with a setpoint held
over a sim.step call.

    hook = ControllerHook(ctrl, setpoint, sim.dt_ctrl_s)
    sim.set_controller(hook)        # any Simulator: a plain callable on the numpy path
    sim.step(0.2)                   # with the kernel built: the whole 0.2 s in one C call

As a callable it is exactly `ctrl.update(state, setpoint, dt_s)[0]`. The kernel instead calls
the controller's compiled CasADi function itself every tick, with the controller's own input
checks (state bounds, quaternion norm, finite outputs; a refused tick holds the last valid
command) and its memory updated in place, so the controller object ends in the state the Python
calls would leave it in. The per-tick ControllerStatus is not produced on that path; a caller
that needs it uses its own callable.

The binding uses the controller's generated-kernel buffers (GeometricController._k and its
input/output arrays, _x_bound, _need_reset, _last_cmd, _load); when any of that is missing or
the controller runs on the casadi.Function backend, bind() returns None and the Simulator
calls the hook from Python, tick by tick.
"""

from __future__ import annotations

import ctypes
import weakref

import numpy as np

from sim.fast.loader import CtrlBinding

_DP = ctypes.POINTER(ctypes.c_double)
# controller -> (its kernel object, binding or None, arrays the binding points into); a hook is
# made per navigation step, the binding once per controller.
_BINDINGS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class ControllerHook:
    """Callable(state, t) -> RotorCommand, and bindable by the fast kernel."""

    def __init__(self, controller, setpoint, dt_s: float):
        self.controller = controller
        self.setpoint = setpoint
        self.dt_s = float(dt_s)
        self.refused_ticks = 0  # ticks whose inputs the controller refused (last command held)
        self.calls = 0  # controller evaluations, both paths

    def __call__(self, state, t_s: float):
        cmd, status = self.controller.update(state, self.setpoint, self.dt_s)
        self.calls += 1
        self.refused_ticks += not status.valid
        return cmd

    # -- kernel side ---------------------------------------------------------------------
    @staticmethod
    def _binding_of(c) -> CtrlBinding | None:
        k = getattr(c, "_k", None)
        try:
            hit = _BINDINGS.get(c)
        except TypeError:  # not weak-referenceable
            return None
        if hit is not None and hit[0] is k:
            return hit[1]
        b, keep = ControllerHook._make_binding(c, k)
        _BINDINGS[c] = (k, b, keep)
        return b

    @staticmethod
    def _make_binding(c, k) -> tuple[CtrlBinding | None, tuple]:
        if getattr(k, "backend", None) != "c":
            return None, ()
        try:
            from controllers.derivation import SETPOINT_LAYOUT

            x, sp, mem = c._x, c._sp, c._mem
            w_out, mem_out = c._w_out, c._mem_out
            x_bound = np.ascontiguousarray(c._x_bound, dtype=float)
            fn = ctypes.cast(k._fn, ctypes.c_void_p).value
            arrays = (x, sp, mem, w_out, mem_out)
            if not all(isinstance(a, np.ndarray) and a.dtype == np.float64
                       and a.flags.c_contiguous for a in arrays):
                return None, ()
            if x.shape != (18,) or w_out.shape != (4,) or x_bound.shape != (18,):
                return None, ()
            if mem_out.shape != mem.shape:
                return None, ()
            b = CtrlBinding()
            b.fn = fn
            b.arg = ctypes.addressof(k._arg)
            b.res = ctypes.addressof(k._res)
            b.iw = ctypes.addressof(k._iw)
            b.w = ctypes.addressof(k._w)
            b.x, b.sp, b.mem = (a.ctypes.data_as(_DP) for a in (x, sp, mem))
            b.w_out, b.mem_out = (a.ctypes.data_as(_DP) for a in (w_out, mem_out))
            b.x_bound = x_bound.ctypes.data_as(_DP)
            b.nx = 18
            b.nmem = mem.shape[0]
            b.reset_idx = SETPOINT_LAYOUT.index("reset")
            b.quat_tol = float(c.limits.quat_norm_tol)
            return b, (x_bound, arrays)  # alive as long as the binding
        except (AttributeError, TypeError, ValueError, KeyError):
            return None, ()

    def bind(self, state) -> CtrlBinding | None:
        """Prepare the controller's inputs for a run of ticks starting at `state`; None when
        the kernel cannot run this controller (or the inputs are refused: the Python path then
        reproduces the refusal tick by tick)."""
        c = self.controller
        b = self._binding_of(c)
        if b is None:
            return None
        try:
            reason = c._load(state, self.setpoint, self.dt_s)  # validates and writes sp
        except Exception:  # noqa: BLE001 - the Python path reports it as the controller does
            return None
        if reason:
            return None
        b.need_reset = 1 if c._need_reset else 0
        last = np.asarray(c._last_cmd, dtype=float)
        b.last_cmd[:] = [float(v) for v in last]
        b.n_invalid = 0
        b.n_calls = 0
        return b

    def unbind(self, b: CtrlBinding, ticks: int) -> None:
        """Hand the controller state back after `ticks` kernel ticks."""
        c = self.controller
        c._need_reset = bool(b.need_reset)
        c._last_cmd = np.array(b.last_cmd[:], dtype=float)
        self.refused_ticks += int(b.n_invalid)
        self.calls += ticks
