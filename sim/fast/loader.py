"""ctypes binding of the fast simulator kernel (sim/fast/kernel.c).

    lib = load_library()            # None when it is not built (or HUAUV_SIM_BACKEND=numpy)
    k = FastKernel(lib, sim)        # constants from the Simulator's params, model and grid
    k.run(sim, n_ticks, ctrl)       # n control ticks in one call

The Simulator's dynamic state lives in one float64 vector (STATE names its slices) that the
kernel reads and writes in place; the Simulator packs its attributes into it before a call and
unpacks them after (sim.simulator does both). Constants that the numpy reference computes with
numpy's own exp/sqrt are computed here with the very same numpy expressions.
"""

from __future__ import annotations

import ctypes
import math
import os
from pathlib import Path

import numpy as np

from controllers.params import GRAVITY_MPS2, RHO_AIR_KGPM3, RHO_WATER_KGPM3
from sim import medium

ABI = 7
NGRID_MAX = 512
_DP = ctypes.POINTER(ctypes.c_double)

# Slices of the state vector; the enum S_* in kernel.c.
STATE = {
    "rotor_speed": slice(0, 4),
    "rotor_cmd": slice(4, 8),
    "thrust": slice(8, 12),
    "buoyancy": slice(12, 15),
    "frac": 15,
    "rotor_water": slice(16, 20),
    "rot": slice(20, 29),
    "wind": slice(29, 32),
    "wind_mean": slice(32, 35),
    "wind_e": 35,
    "wind_noise": 36,
    "wind_on": 37,
    "current": slice(38, 41),
    "frozen": 41,
    "frozen_qpos": slice(42, 49),
    "contact": 49,
    "buoyancy_torque": slice(50, 53),
    "torque_eq": slice(53, 57),
}
STATE_SIZE = 57
# Per-tick record for the navigation sensors; R_* in kernel.c.
REC = {"time": 0, "qpos": slice(1, 8), "rot": slice(8, 17), "omega": slice(17, 20), "acc": slice(20, 23)}
REC_SIZE = 23


class FastKernelError(RuntimeError):
    pass


class Params(ctypes.Structure):
    _fields_ = [
        ("n_sub", ctypes.c_int),
        ("body_id", ctypes.c_int),
        ("ngrid", ctypes.c_int),
        ("pad_", ctypes.c_int),
        ("water_z", ctypes.c_double),
        ("cell_h", ctypes.c_double),
        ("full_buoyancy", ctypes.c_double),
        ("cob_h", ctypes.c_double),
        ("grid", ctypes.c_double * (3 * NGRID_MAX)),
        ("rotor_pos", ctypes.c_double * 12),
        ("drag", ctypes.c_double * 24),
        ("added_mass", ctypes.c_double * 3),
        ("added_inertia", ctypes.c_double * 3),
        ("mass", ctypes.c_double),
        ("inertia", ctypes.c_double * 3),
        ("gravity", ctypes.c_double),
        ("spin_km", ctypes.c_double * 4),
        ("dt_ctrl", ctypes.c_double),
        ("rho_air", ctypes.c_double),
        ("rho_water", ctypes.c_double),
        ("kf_air", ctypes.c_double),
        ("w_max_air", ctypes.c_double),
        ("tau_up", ctypes.c_double),
        ("tau_down", ctypes.c_double),
        ("reversible", ctypes.c_double),
        ("rotor_radius", ctypes.c_double),
        ("vent_a", ctypes.c_double),
        ("vent_b", ctypes.c_double),
        ("vent_c", ctypes.c_double),
        ("k_jt", ctypes.c_double),
        ("k_jq", ctypes.c_double),
        ("reverse_ratio", ctypes.c_double),
    ]


MAXRAY = 128


class RayParams(ctypes.Structure):
    _fields_ = [
        ("kind", ctypes.c_int),
        ("site", ctypes.c_int),
        ("body_exclude", ctypes.c_int),
        ("nray", ctypes.c_int),
        ("elev_rays", ctypes.c_int),
        ("nbins", ctypes.c_int),
        ("levelled", ctypes.c_int),
        ("pad_", ctypes.c_int),
        ("cutoff", ctypes.c_double),
        ("obs_max", ctypes.c_double),
        ("water_z", ctypes.c_double),
        ("sigma", ctypes.c_double),
        ("speckle", ctypes.c_double),
        ("dropout_p", ctypes.c_double),
        ("bin_width", ctypes.c_double),
        ("groups", ctypes.c_ubyte * 8),
        ("dirs", ctypes.c_double * (3 * MAXRAY)),
    ]


class CtrlBinding(ctypes.Structure):
    _fields_ = [
        ("fn", ctypes.c_void_p),
        ("arg", ctypes.c_void_p),
        ("res", ctypes.c_void_p),
        ("iw", ctypes.c_void_p),
        ("w", ctypes.c_void_p),
        ("x", _DP),
        ("sp", _DP),
        ("mem", _DP),
        ("w_out", _DP),
        ("mem_out", _DP),
        ("x_bound", _DP),
        ("nx", ctypes.c_longlong),
        ("nmem", ctypes.c_longlong),
        ("reset_idx", ctypes.c_longlong),
        ("need_reset", ctypes.c_longlong),
        ("quat_tol", ctypes.c_double),
        ("last_cmd", ctypes.c_double * 4),
        ("n_invalid", ctypes.c_longlong),
        ("n_calls", ctypes.c_longlong),
    ]


_LIB: ctypes.CDLL | None = None
_LIB_TRIED = False
_LIB_ERROR = ""


def backend_request() -> str:
    """HUAUV_SIM_BACKEND: "auto" (default: the kernel if built), "c" or "numpy"."""
    return os.environ.get("HUAUV_SIM_BACKEND", "auto")


def load_library(required: bool = False) -> ctypes.CDLL | None:
    """The built kernel library, or None (it is not built, or does not match this mujoco)."""
    global _LIB, _LIB_TRIED, _LIB_ERROR
    if not _LIB_TRIED:
        _LIB_TRIED = True
        try:
            _LIB = _open()
        except (OSError, FileNotFoundError, FastKernelError, ImportError) as exc:
            _LIB, _LIB_ERROR = None, f"{type(exc).__name__}: {exc}"
    if _LIB is None and required:
        raise FastKernelError(f"fast simulator kernel unavailable ({_LIB_ERROR}); "
                              "run python -m sim.fast.build")
    return _LIB


def _open() -> ctypes.CDLL:
    import mujoco

    from sim.fast.build import library_path

    path: Path = library_path()
    if not path.exists():
        raise FileNotFoundError(f"not built: {path}")
    lib = ctypes.CDLL(str(path))
    if lib.huauv_fast_abi() != ABI:
        raise FastKernelError("kernel ABI mismatch")
    if lib.huauv_fast_sizeof_params() != ctypes.sizeof(Params):
        raise FastKernelError("Params layout mismatch")
    if lib.huauv_fast_sizeof_ctrl() != ctypes.sizeof(CtrlBinding):
        raise FastKernelError("CtrlBinding layout mismatch")
    if lib.huauv_fast_sizeof_rays() != ctypes.sizeof(RayParams):
        raise FastKernelError("RayParams layout mismatch")
    if lib.huauv_fast_state_size() != STATE_SIZE or lib.huauv_fast_record_size() != REC_SIZE:
        raise FastKernelError("state/record layout mismatch")
    if lib.huauv_fast_mj_version() != mujoco.mj_version():
        raise FastKernelError("built against another MuJoCo")
    f = lib.huauv_fast_run
    f.restype = ctypes.c_int
    f.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.POINTER(Params), ctypes.c_void_p,
                  ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
    g = lib.huauv_fast_obs_ranges
    g.restype = ctypes.c_int
    g.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.POINTER(RayParams), ctypes.c_void_p,
                  ctypes.c_void_p, ctypes.c_void_p]
    return lib


class FastKernel:
    """The kernel bound to one Simulator's model, data and constants."""

    def __init__(self, lib: ctypes.CDLL, sim):
        m = sim.m
        if m.nq != 7 or m.nv != 6 or m.nu != 4:
            raise FastKernelError(f"model has nq={m.nq} nv={m.nv} nu={m.nu}; the kernel needs 7/6/4")
        self._lib = lib
        self._run = lib.huauv_fast_run
        p, grid = sim.p, sim._grid
        n = grid.points_body.shape[1]
        if n > NGRID_MAX:
            raise FastKernelError(f"hull grid of {n} cells > {NGRID_MAX}")
        P = Params()
        P.n_sub = sim.n_sub
        P.body_id = sim.body_id
        P.ngrid = n
        P.water_z = float(sim.water_z)
        P.cell_h = float(grid.cell_height_m)
        P.full_buoyancy = float(p.full_buoyancy_n)
        P.cob_h = float(p.cob_height_m)
        g = np.ascontiguousarray(grid.points_body, dtype=float)
        ctypes.memmove(P.grid, g.ctypes.data, g.nbytes)
        P.rotor_pos[:] = np.ascontiguousarray(sim._rotor_pos_b, dtype=float).ravel().tolist()
        drag = []
        for md in (p.air_drag, p.water_drag):
            for f in (md.lin_nspm, md.quad_ns2pm2, md.ang_lin_nmsprad, md.ang_quad_nms2prad2):
                drag.extend(float(v) for v in f)
        P.drag[:] = drag
        P.added_mass[:] = [float(v) for v in p.added_mass_kg]
        P.added_inertia[:] = [float(v) for v in p.added_inertia_kgm2]
        P.mass = float(p.mass_kg)
        P.inertia[:] = [float(v) for v in p.inertia_kgm2]
        P.gravity = GRAVITY_MPS2
        P.spin_km[:] = [float(-s * p.moment_constant_m) for s in p.rotor_spin]
        P.dt_ctrl = float(sim.dt_ctrl_s)
        P.rho_air, P.rho_water = RHO_AIR_KGPM3, RHO_WATER_KGPM3
        P.kf_air = float(p.thrust_coeff_air_nps2)
        P.w_max_air = float(p.max_rotor_speed_air_radps)
        P.tau_up, P.tau_down = float(p.motor_tau_up_s), float(p.motor_tau_down_s)
        P.reversible = 1.0 if p.reversible_in_water else 0.0
        P.rotor_radius = float(p.rotor_radius_m)
        P.vent_a, P.vent_b, P.vent_c = medium.VENT_A, medium.VENT_B, medium.VENT_C
        P.k_jt, P.k_jq = (float(k) for k in p.prop_inflow_gains())
        P.reverse_ratio = float(p.prop_reverse_ratio)
        self.params = P
        self._pp = ctypes.pointer(P)
        self.state = np.zeros(STATE_SIZE)
        self._m_addr = m._address
        self._d_addr = sim.d._address
        self._st_addr = self.state.ctypes.data
        # True: keep MuJoCo's profiling timers (d.timer) running in the kernel's steps.
        self.profile = os.environ.get("HUAUV_SIM_PROFILE", "") not in ("", "0")

    def run(self, n: int, ctrl: CtrlBinding | None, wind_normals: np.ndarray | None,
            rec: np.ndarray | None) -> int:
        return self._run(
            self._m_addr, self._d_addr, self._pp, self._st_addr,
            ctypes.addressof(ctrl) if ctrl is not None else None, n,
            wind_normals.ctypes.data if wind_normals is not None else None,
            rec.ctypes.data if rec is not None else None, 1 if self.profile else 0,
        )


def ou_factors(dt_s: float, sigma: float, tau_s: float) -> tuple[float, float]:
    """(e, noise) exactly as medium.OrnsteinUhlenbeck.step computes them."""
    e = math.exp(-dt_s / tau_s)
    return e, sigma * math.sqrt(1.0 - e * e)


class ObsRanges:
    """The observation's 20 ranges of Simulator.obs_ranges in one C call per scan:
    RangeSensors.lidar/sonar(full=False) and reduce_to_obs, with the random draws made here by
    the same Generator calls, in the same order and under the same conditions as sim/sensors.py
    makes them."""

    def __init__(self, lib: ctypes.CDLL, sim):
        from sim import sensors as sn
        from sim.model import RAY_GROUPS

        rs = sim.ranges
        nz = rs.noise
        self._fn = lib.huauv_fast_obs_ranges
        self._m, self._d = sim.m._address, sim.d._address
        self._water_z = float(rs.water_z)
        self._band = float(nz.surface_band_m)
        self.obs_max = float(nz.lidar_max_range_m)
        self.out = np.zeros(sn.N_RANGES)
        self._out_addr = self.out.ctypes.data
        self.params = {}
        for kind, site, buf, cutoff in (
            ("lidar", rs.lidar_site, rs._lidar_obs, nz.lidar_max_range_m),
            ("sonar", rs.sonar_site, rs._sonar_obs, nz.sonar_max_range_m),
        ):
            dirs = np.ascontiguousarray(buf.dirs_body, dtype=float)
            if len(dirs) > MAXRAY:
                raise FastKernelError(f"{len(dirs)} rays > {MAXRAY}")
            P = RayParams()
            P.kind = 0 if kind == "lidar" else 1
            P.site = site
            P.body_exclude = rs.body_id
            P.nray = len(dirs)
            P.elev_rays = sn.SONAR_ELEV_RAYS
            P.nbins = sn.SONAR_BINS
            P.levelled = 1 if (kind == "sonar" and sn.SONAR_LEVELLED) else 0
            P.cutoff = float(cutoff)
            P.obs_max = self.obs_max
            P.water_z = self._water_z
            P.sigma = float(nz.lidar_sigma_m)
            P.speckle = float(nz.sonar_speckle)
            P.dropout_p = float(nz.surface_dropout_prob)
            P.bin_width = float(nz.sonar_max_range_m / sn.SONAR_BINS)
            P.groups[: len(RAY_GROUPS)] = [int(g) for g in RAY_GROUPS]
            ctypes.memmove(P.dirs, dirs.ctypes.data, dirs.nbytes)
            self.params[kind] = (ctypes.pointer(P), site, len(dirs))
        self._n_beams = sn.N_RANGES

    def scan(self, kind: str, d, rng: np.random.Generator) -> np.ndarray:
        """Call with mj_kinematics current. Returns a new array of the 20 ranges."""
        pp, site, nray = self.params[kind]
        z = float(d.site_xpos[site, 2])
        wz = self._water_z
        if (z <= wz) if kind == "lidar" else (z >= wz):  # the sensor is in the wrong medium
            return np.full(self._n_beams, self.obs_max)
        normals = rng.standard_normal(nray)
        uniforms = rng.random(self._n_beams) if abs(z - wz) < self._band else None
        self._fn(self._m, self._d, pp, normals.ctypes.data,
                 uniforms.ctypes.data if uniforms is not None else None, self._out_addr)
        return self.out.copy()
