"""Run-time kernels for the generated functions: the compiled C through ctypes, or the
casadi.Function itself (the fallback), behind one interface.

A kernel owns float64 input and output buffers; the caller writes the inputs in place,
calls the kernel, and reads the outputs in place. No allocation happens per call.

    k = load_kernel("huauv_ctrl_step")          # C if the library is built, else casadi
    k.inputs[0][:] = x; ...; k(); k.outputs[0]  # rotor speeds
"""

from __future__ import annotations

import ctypes
import os
from pathlib import Path

import numpy as np

from controllers.build import library_path

_DP = ctypes.POINTER(ctypes.c_double)


class KernelError(RuntimeError):
    pass


class CKernel:
    """A generated function from the compiled library."""

    backend = "c"

    def __init__(self, name: str, lib_path: Path):
        lib = ctypes.CDLL(str(lib_path))
        if lib.huauv_controller_casadi_int_size() != ctypes.sizeof(ctypes.c_longlong):
            raise KernelError("casadi_int size mismatch")
        if lib.huauv_controller_casadi_real_size() != ctypes.sizeof(ctypes.c_double):
            raise KernelError("casadi_real size mismatch")
        self.name = name
        self._lib = lib

        def fn(suffix, restype, argtypes):
            f = getattr(lib, f"{name}{suffix}")
            f.restype, f.argtypes = restype, argtypes
            return f

        n_in = fn("_n_in", ctypes.c_longlong, [])()
        n_out = fn("_n_out", ctypes.c_longlong, [])()
        sp_in = fn("_sparsity_in", ctypes.POINTER(ctypes.c_longlong), [ctypes.c_longlong])
        sp_out = fn("_sparsity_out", ctypes.POINTER(ctypes.c_longlong), [ctypes.c_longlong])
        self.inputs = [np.zeros(self._dense_rows(sp_in(i))) for i in range(n_in)]
        self.outputs = [np.zeros(self._dense_rows(sp_out(i))) for i in range(n_out)]
        sz = [ctypes.c_longlong() for _ in range(4)]
        fn("_work", ctypes.c_int, [ctypes.POINTER(ctypes.c_longlong)] * 4)(*sz)
        sz_arg, sz_res, sz_iw, sz_w = (int(s.value) for s in sz)
        self._arg = (_DP * max(sz_arg, n_in))(*[a.ctypes.data_as(_DP) for a in self.inputs])
        self._res = (_DP * max(sz_res, n_out))(*[a.ctypes.data_as(_DP) for a in self.outputs])
        self._iw = (ctypes.c_longlong * max(sz_iw, 1))()
        self._w = (ctypes.c_double * max(sz_w, 1))()
        self._fn = fn("", ctypes.c_int, None)
        fn("_incref", None, [])()
        arg, res, iw, w = self._arg, self._res, self._iw, self._w
        f = self._fn

        def call() -> None:
            if f(arg, res, iw, w, 0):
                raise KernelError(f"{name} returned an error")

        self._call = call

    @staticmethod
    def _dense_rows(sp) -> int:
        # CasADi's compressed pattern: (nrow, ncol, 1) when dense, else (nrow, ncol, colind
        # starting with 0, row...).
        nrow, ncol = sp[0], sp[1]
        dense = sp[2] == 1 or (ncol == 1 and sp[3] == nrow)
        if ncol != 1 or not dense:
            raise KernelError("generated function has a non-dense or non-column argument")
        return int(nrow)

    def __call__(self) -> None:
        self._call()


class CasadiKernel:
    """The same function evaluated by CasADi's virtual machine (no compiler needed)."""

    backend = "casadi"

    def __init__(self, name: str):
        from controllers.derivation import controller_functions

        f = controller_functions()[name]
        self.name = name
        self.inputs = [np.zeros(f.size1_in(i)) for i in range(f.n_in())]
        self.outputs = [np.zeros(f.size1_out(i)) for i in range(f.n_out())]
        buf, trigger = f.buffer()
        for i, a in enumerate(self.inputs):
            buf.set_arg(i, memoryview(a))
        for i, a in enumerate(self.outputs):
            buf.set_res(i, memoryview(a))
        self._buf = buf  # keeps the memoryviews alive
        self._call = trigger

    def __call__(self) -> None:
        self._call()


def load_kernel(name: str, backend: str = "auto", lib_path: Path | None = None):
    """backend: "c" (the library, or KernelError), "casadi", or "auto" (C if built, else
    casadi). HUAUV_CONTROLLER_BACKEND=c|casadi overrides "auto". lib_path: a library other
    than the default build's."""
    if backend not in ("auto", "c", "casadi"):
        raise ValueError(f"backend must be auto, c or casadi, not {backend!r}")
    if backend == "auto":
        backend = os.environ.get("HUAUV_CONTROLLER_BACKEND", "auto")
    if backend == "casadi":
        return CasadiKernel(name)
    lib = Path(lib_path) if lib_path is not None else library_path()
    if lib.exists():
        return CKernel(name, lib)
    if backend == "c":
        raise KernelError(f"no compiled library at {lib}; run python -m controllers.build")
    return CasadiKernel(name)


def c_available() -> bool:
    return library_path().exists()
