"""The relative-localization EKF: pure predict/update functions under a thin filterpy class.

`predict` and `update` are pure functions of (state, covariance, input) that return new arrays;
`RelativeEkf` (an `filterpy.kalman.ExtendedKalmanFilter`, so `x`, `P`, `F`, `Q`, `y`, `S`,
`SI`, `K`, `R`, `x_prior`, `P_prior`, `x_post`, `P_post`, `mahalanobis` and `log_likelihood`
mean what they mean in filterpy) owns what a module around a pure filter owns: timestamps,
input validation, the medium gates, source availability, counters and the relative target.

Messages are the sim's (`controllers.measurements`); `process(msg)` takes any of them in time order and
`process_all(msgs)` sorts a batch first. Every rejected message is counted in `rejected` (by
reason) and `rejected_by` (by (source, reason)); the state is never touched by one.
Reasons: "nan" (a non-finite value or a non-positive sigma), "out_of_order" (a timestamp
earlier than the filter's time, or a message not newer than its source's previous one),
"invalid" (a quaternion far from unit norm), "medium" (the source cannot work where the vehicle
is), "outlier" (chi-square gate), "uninitialized" (before the first position fix),
"no_attitude" (an IMU sample before any attitude), "numerical" (an S that is not positive
definite or a non-finite result).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from scipy.stats import chi2

from controllers.measurements import (
    AttitudeSample,
    BaroReading,
    DepthReading,
    ImuSample,
    Measurement,
    PositionFix,
    UsblFix,
)
from huauv_stack.companion.ekf import _generated as gen
from huauv_stack.companion.ekf.params import EkfParams
from huauv_stack.companion.ekf.relative import RelativeTarget, relative_target

NX = 9
P_IDX = slice(0, 3)
V_IDX = slice(3, 6)
B_IDX = slice(6, 9)
SOURCES = ("position", "usbl", "depth", "baro")
_I9 = np.eye(NX)
_HUGE = 1e100  # an innovation beyond this (m) is an outlier without arithmetic


def _constant(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


# the measurement Jacobians are constant: the generated functions' own, computed once
_H_POSITION = _constant(gen.meas_position(np.zeros(NX))[1])
_H_DEPTH = _constant(gen.meas_depth(np.zeros(NX), 0.0)[1])
_H_BARO = _constant(gen.meas_baro(np.zeros(NX), 0.0)[1])


# ----------------------------------------------------------------------------- pure functions


def process_noise_diag(dt: float, params: EkfParams) -> np.ndarray:
    """Variances of the discrete noise w = (w_acc, w_bias, w_att) over one interval dt > 0."""
    acc = params.accel_noise_density_mps2rthz**2 / dt
    bias = params.accel_bias_random_walk_mps3rthz**2 * dt
    att = params.attitude_sigma_rad**2
    return np.array([acc, acc, acc, bias, bias, bias, att, att, att])


def process(x, f_b, q, dt: float, g: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """gen.process (x_next, F, G) written by hand for speed: the generated function's scalar
    operations, in its order (so the same floats, bit for bit: tests/test_ekf_model.py), with
    the arrays built in one call each instead of zeros + fancy-index assignment."""
    x0, x1, x2, v0, v1, v2, b0, b1, b2 = np.asarray(x, dtype=float).reshape(-1).tolist()
    f0, f1, f2 = np.asarray(f_b, dtype=float).reshape(-1).tolist()
    q0, q1, q2, q3 = np.asarray(q, dtype=float).reshape(-1).tolist()
    dt = float(dt)
    g = float(g)
    r00 = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    r01 = 2.0 * (q1 * q2 - q0 * q3)
    r02 = 2.0 * (q1 * q3 + q0 * q2)
    r10 = 2.0 * (q1 * q2 + q0 * q3)
    r11 = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    r12 = 2.0 * (q2 * q3 - q0 * q1)
    r20 = 2.0 * (q1 * q3 - q0 * q2)
    r21 = 2.0 * (q2 * q3 + q0 * q1)
    r22 = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
    d0, d1, d2 = f0 - b0, f1 - b1, f2 - b2
    h = dt * dt / 2.0
    a0 = r00 * d0 + r01 * d1 + r02 * d2
    a1 = r10 * d0 + r11 * d1 + r12 * d2
    a2 = r20 * d0 + r21 * d1 + r22 * d2 - g
    x_next = np.array([x0 + v0 * dt + a0 * h, x1 + v1 * dt + a1 * h, x2 + v2 * dt + a2 * h,
                       v0 + a0 * dt, v1 + a1 * dt, v2 + a2 * dt, b0, b1, b2])
    hr = (-(h * r00), -(h * r01), -(h * r02), -(h * r10), -(h * r11), -(h * r12),
          -(h * r20), -(h * r21), -(h * r22))
    tr = (-(dt * r00), -(dt * r01), -(dt * r02), -(dt * r10), -(dt * r11), -(dt * r12),
          -(dt * r20), -(dt * r21), -(dt * r22))
    F = np.array([
        1.0, 0.0, 0.0, dt, 0.0, 0.0, hr[0], hr[1], hr[2],
        0.0, 1.0, 0.0, 0.0, dt, 0.0, hr[3], hr[4], hr[5],
        0.0, 0.0, 1.0, 0.0, 0.0, dt, hr[6], hr[7], hr[8],
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0, tr[0], tr[1], tr[2],
        0.0, 0.0, 0.0, 0.0, 1.0, 0.0, tr[3], tr[4], tr[5],
        0.0, 0.0, 0.0, 0.0, 0.0, 1.0, tr[6], tr[7], tr[8],
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    ]).reshape(9, 9)
    # d(a)/d(attitude noise): the columns of R [d]x, row by row of R
    c6 = (d1 * r02 - d2 * r01, d1 * r12 - d2 * r11, d1 * r22 - d2 * r21)
    c7 = (d2 * r00 - d0 * r02, d2 * r10 - d0 * r12, d2 * r20 - d0 * r22)
    c8 = (d0 * r01 - d1 * r00, d0 * r11 - d1 * r10, d0 * r21 - d1 * r20)
    G = np.array([
        hr[0], hr[1], hr[2], 0.0, 0.0, 0.0, h * c6[0], h * c7[0], h * c8[0],
        hr[3], hr[4], hr[5], 0.0, 0.0, 0.0, h * c6[1], h * c7[1], h * c8[1],
        hr[6], hr[7], hr[8], 0.0, 0.0, 0.0, h * c6[2], h * c7[2], h * c8[2],
        tr[0], tr[1], tr[2], 0.0, 0.0, 0.0, dt * c6[0], dt * c7[0], dt * c8[0],
        tr[3], tr[4], tr[5], 0.0, 0.0, 0.0, dt * c6[1], dt * c7[1], dt * c8[1],
        tr[6], tr[7], tr[8], 0.0, 0.0, 0.0, dt * c6[2], dt * c7[2], dt * c8[2],
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
    ]).reshape(9, 9)
    return x_next, F, G


def predict(
    x: np.ndarray, P: np.ndarray, f_b: np.ndarray, q: np.ndarray, dt: float, params: EkfParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One IMU interval: specific force f_b (body, m/s^2) and attitude q (w, x, y, z, unit) held
    over dt > 0 s. Returns (x, P, F, Q) with Q = G diag(w) G^T the process noise added."""
    x_next, F, G = process(x, f_b, q, dt, params.gravity_mps2)
    Q = (G * process_noise_diag(dt, params)) @ G.T
    P_next = F @ P @ F.T + Q
    return x_next, 0.5 * (P_next + P_next.T), F, Q


@dataclass(frozen=True)
class Innovation:
    """One update's innovation y = z - h(x), its covariance S = H P H^T + R and d2 = y^T S^-1 y
    (the squared Mahalanobis distance, chi-square with len(y) degrees of freedom if the filter
    is consistent), whether it passed the gate, and why not."""

    source: str
    t_s: float
    y: np.ndarray
    S: np.ndarray
    d2: float
    gate_d2: float
    accepted: bool
    reason: str = ""

    @property
    def mahalanobis(self) -> float:
        return math.sqrt(self.d2)

    @property
    def nis(self) -> float:
        return self.d2


@dataclass(frozen=True)
class UpdateResult:
    x: np.ndarray
    P: np.ndarray
    y: np.ndarray
    S: np.ndarray
    SI: np.ndarray | None
    K: np.ndarray | None
    d2: float
    accepted: bool
    reason: str


def update(
    x: np.ndarray,
    P: np.ndarray,
    z: np.ndarray,
    h: np.ndarray,
    H: np.ndarray,
    R: np.ndarray,
    gate_d2: float = math.inf,
) -> UpdateResult:
    """Kalman update with the Joseph form, gated: rejected (state untouched) when
    y^T S^-1 y > gate_d2 or when S is not positive definite."""
    y = z - h
    PHT = P @ H.T
    S = H @ PHT + R
    far = not abs(float(y[0])) < _HUGE if len(y) == 1 else not float(np.abs(y).max()) < _HUGE
    if far:  # astronomically far (d2 would overflow)
        return UpdateResult(x, P, y, S, None, None, math.inf, False, "outlier")
    if len(y) == 1:
        s = float(S[0, 0])
        if not (s > 0.0 and math.isfinite(s)):
            return UpdateResult(x, P, y, S, None, None, math.inf, False, "numerical")
        SI = np.array([[1.0 / s]])
        d2 = float(y[0] * y[0]) / s
    else:
        S = 0.5 * (S + S.T)
        try:
            L = np.linalg.cholesky(S)
        except np.linalg.LinAlgError:
            return UpdateResult(x, P, y, S, None, None, math.inf, False, "numerical")
        Linv = np.linalg.inv(L)
        SI = Linv.T @ Linv
        u = Linv @ y
        d2 = float(u @ u)
    if not math.isfinite(d2):
        return UpdateResult(x, P, y, S, SI, None, math.inf, False, "numerical")
    if d2 > gate_d2:
        return UpdateResult(x, P, y, S, SI, None, d2, False, "outlier")
    K = PHT @ SI
    x_new = x + K @ y
    I_KH = _I9 - K @ H
    P_new = I_KH @ P @ I_KH.T + K @ R @ K.T
    P_new = 0.5 * (P_new + P_new.T)
    if not (np.isfinite(x_new).all() and np.isfinite(P_new).all()):
        return UpdateResult(x, P, y, S, SI, K, d2, False, "numerical")
    return UpdateResult(x_new, P_new, y, S, SI, K, d2, True, "")


def initial_covariance(position_sigma_m: np.ndarray, params: EkfParams) -> np.ndarray:
    P = np.zeros((NX, NX))
    P[P_IDX, P_IDX] = np.diag(np.asarray(position_sigma_m, float) ** 2)
    P[V_IDX, V_IDX] = np.eye(3) * params.init_velocity_sigma_mps**2
    P[B_IDX, B_IDX] = np.eye(3) * params.accel_turn_on_bias_sigma_mps2**2
    return P


def _finite(*values) -> bool:
    for v in values:
        if isinstance(v, float):
            if not math.isfinite(v):
                return False
        elif not np.isfinite(v).all():
            return False
    return True


# ----------------------------------------------------------------------------- the thin class

# Order among messages with the same timestamp: the attitude first (the IMU step uses it), then
# the IMU step that ends at that time, then the aiding measurements.
_ORDER = {AttitudeSample: 0, ImuSample: 1}


class RelativeEkf(ExtendedKalmanFilter):
    """Position, velocity and accelerometer bias of the vehicle from IMU + attitude prediction
    and position-fix / USBL / depth / barometer updates, gated by medium and availability.

    Without x0 the filter initialises itself at the first PositionFix or UsblFix."""

    def __init__(
        self,
        params: EkfParams | None = None,
        *,
        x0: np.ndarray | None = None,
        P0: np.ndarray | None = None,
        t0_s: float | None = None,
        log_innovations: bool = False,
    ):
        super().__init__(dim_x=NX, dim_z=3)
        self.params = params if params is not None else EkfParams()
        p = self.params
        self.x = np.zeros(NX)
        self.P = np.eye(NX)
        self.t_s: float | None = t0_s
        self.initialized = False
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.have_attitude = False
        self.f_b: np.ndarray | None = None
        self.last_imu_t_s = -math.inf
        self.last_attitude_t_s = -math.inf
        self.accepted: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        self.rejected_by: Counter[tuple[str, str]] = Counter()
        self.events: Counter[str] = Counter()  # imu_gap, gate_reset
        self.innovations: dict[str, Innovation] = {}  # the latest, per source
        # every gated update's innovation, in order (for NIS checks), when asked for
        self.innovation_log: list[Innovation] | None = [] if log_innovations else None
        self.last_accepted_t_s: dict[str, float] = {s: -math.inf for s in SOURCES}
        self._last_seen_t_s: dict[str, float] = {s: -math.inf for s in SOURCES}
        self._consecutive_rejects: dict[str, int] = {s: 0 for s in SOURCES}
        self._gate_d2 = {k: float(chi2.ppf(p.gate_probability, k)) for k in (1, 3)}
        if x0 is not None:
            P0 = P0 if P0 is not None else initial_covariance(np.full(3, 1.0), p)
            self.initialize(x0, P0, t0_s)

    # ----- state access
    @property
    def position(self) -> np.ndarray:
        return self.x[P_IDX].copy()

    @property
    def velocity(self) -> np.ndarray:
        return self.x[V_IDX].copy()

    @property
    def accel_bias(self) -> np.ndarray:
        return self.x[B_IDX].copy()

    @property
    def position_cov(self) -> np.ndarray:
        return self.P[P_IDX, P_IDX].copy()

    @property
    def yaw(self) -> float:
        return float(gen.yaw_of_quat(self.q)[0])

    def initialize(self, x0: np.ndarray, P0: np.ndarray, t_s: float | None) -> None:
        x0 = np.asarray(x0, float).reshape(NX)
        P0 = np.asarray(P0, float).reshape(NX, NX)
        if not _finite(x0, P0):
            raise ValueError("x0 and P0 must be finite")
        np.linalg.cholesky(0.5 * (P0 + P0.T))  # raises unless positive definite
        self.x, self.P = x0.copy(), 0.5 * (P0 + P0.T)
        self.t_s = t_s
        self.initialized = True
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()
        self.x_post, self.P_post = self.x.copy(), self.P.copy()

    # ----- bookkeeping
    def _reject(self, source: str, reason: str) -> bool:
        self.rejected[reason] += 1
        self.rejected_by[(source, reason)] += 1
        return False

    def _stale(self, t_s: float) -> bool:
        return self.t_s is not None and t_s < self.t_s

    def _out_of_order(self, source: str, t_s: float) -> bool:
        """Earlier than the filter's time, or not newer than this source's previous message
        (a repeat would count the same information twice)."""
        if self._stale(t_s) or t_s <= self._last_seen_t_s[source]:
            return True
        self._last_seen_t_s[source] = t_s
        return False

    # ----- prediction
    def _propagate(self, t_s: float, f_b: np.ndarray | None) -> None:
        """Move the estimate from self.t_s to t_s with specific force f_b held over the gap."""
        if self.t_s is None:
            self.t_s = t_s
            return
        dt = t_s - self.t_s
        if dt <= 0.0:
            return
        if dt > self.params.max_imu_gap_s:
            self.events["imu_gap"] += 1
        q = self.q
        if f_b is None:
            # No IMU sample yet: a constant-velocity step (level, the force cancels gravity).
            q = np.array([1.0, 0.0, 0.0, 0.0])
            f_b = np.array([0.0, 0.0, self.params.gravity_mps2]) + self.x[B_IDX]
        x, P, F, Q = predict(self.x, self.P, f_b, q, dt, self.params)
        if not (np.isfinite(x).all() and np.isfinite(P).all()):
            self.rejected["numerical"] += 1
            self.rejected_by[("imu", "numerical")] += 1
            self.t_s = t_s
            return
        self.x, self.P, self.F, self.Q = x, P, F, Q
        self.x_prior, self.P_prior = x, P
        self.t_s = t_s

    def predict_imu(self, s: ImuSample) -> bool:
        """IMU step: the sample's specific force integrated over the interval that ends at its
        timestamp, with the latest attitude."""
        t = float(s.t_s)
        if not _finite(t, s.accel_mps2):
            return self._reject("imu", "nan")
        if t <= self.last_imu_t_s or self._stale(t):
            return self._reject("imu", "out_of_order")
        if not self.have_attitude:
            return self._reject("imu", "no_attitude")
        f_b = np.asarray(s.accel_mps2, float).reshape(3)
        self.last_imu_t_s = t
        if not self.initialized:
            self.f_b = f_b
            return self._reject("imu", "uninitialized")
        self._propagate(t, f_b)
        self.f_b = f_b
        self.accepted["imu"] += 1
        return True

    def set_attitude(self, s: AttitudeSample) -> bool:
        t = float(s.t_s)
        q = np.asarray(s.quat_wxyz, float).reshape(4)
        if not _finite(t, q):
            return self._reject("attitude", "nan")
        if t < self.last_attitude_t_s:
            return self._reject("attitude", "out_of_order")
        n = math.hypot(*q.tolist())
        if abs(n - 1.0) > 0.1:
            return self._reject("attitude", "invalid")
        self.q = q / n
        self.have_attitude = True
        self.last_attitude_t_s = t
        self.accepted["attitude"] += 1
        return True

    def predict_to(self, t_s: float) -> None:
        """Dead-reckon to t_s with the last IMU sample held (for a measurement or a query)."""
        if self.initialized and self.t_s is not None and t_s > self.t_s:
            self._propagate(t_s, self.f_b)

    # ----- updates
    def _medium_blocked(self, source: str) -> bool:
        """True when the estimate is sure (medium_gate_sigmas) the vehicle is where the source
        cannot work: the height over the surface is what decides."""
        p = self.params
        height = self.x[2] - p.water_z_m
        k = p.medium_gate_sigmas * math.sqrt(max(self.P[2, 2], 0.0)) + p.medium_gate_margin_m
        if source == "position":
            return height + k < p.position_min_height_m
        if source == "baro":
            return height + k < p.baro_min_height_m
        if source == "usbl":
            return -height + k < p.usbl_min_depth_m
        return -height + k < p.depth_min_depth_m  # depth

    def _apply(self, source, t, z, h, H, R) -> bool:
        gate = self._gate_d2[len(z)]
        res = update(self.x, self.P, z, h, H, R, gate)
        if not res.accepted and res.reason == "outlier":
            self._consecutive_rejects[source] += 1
            if self._consecutive_rejects[source] >= self.params.gate_reset_count:
                # Many consecutive rejections mean the estimate, not the source, is wrong (e.g.
                # after a long dead-reckoning): widen the covariance to cover the innovation.
                self.events["gate_reset"] += 1
                P = self.P + H.T @ np.diag(res.y**2) @ H
                res = update(self.x, P, z, h, H, R, math.inf)
        inn = Innovation(source, t, res.y, res.S, res.d2, gate, res.accepted, res.reason)
        self.innovations[source] = inn
        if self.innovation_log is not None:
            self.innovation_log.append(inn)
        if not res.accepted:
            return self._reject(source, res.reason)
        self._consecutive_rejects[source] = 0
        self.x, self.P = res.x, res.P
        self.y, self.S, self.SI, self.K, self.R, self.z = res.y, res.S, res.SI, res.K, R, z
        self.x_post, self.P_post = res.x, res.P
        self._mahalanobis = math.sqrt(res.d2)
        self._log_likelihood = None
        self._likelihood = None
        self.accepted[source] += 1
        self.last_accepted_t_s[source] = t
        return True

    def _position_update(self, source: str, t: float, pos, sigma) -> bool:
        pos = np.asarray(pos, float).reshape(3)
        sigma = np.asarray(sigma, float).reshape(3)
        if not _finite(t, pos, sigma) or np.any(sigma <= 0.0):
            return self._reject(source, "nan")
        if self._out_of_order(source, t):
            return self._reject(source, "out_of_order")
        p = self.params
        # The fix itself says the source could not work there (by more than its own noise).
        height = pos[2] - p.water_z_m
        tol = p.medium_gate_sigmas * sigma[2]
        if source == "position" and height + tol < p.position_min_height_m:
            return self._reject(source, "medium")
        if source == "usbl" and -height + tol < p.usbl_min_depth_m:
            return self._reject(source, "medium")
        if not self.initialized:
            self.initialize(np.r_[pos, np.zeros(6)], initial_covariance(sigma, p), t)
            self.accepted[source] += 1
            self.last_accepted_t_s[source] = t
            return True
        self.predict_to(t)
        if self._medium_blocked(source):
            return self._reject(source, "medium")
        return self._apply(source, t, pos, self.x[P_IDX].copy(), _H_POSITION, np.diag(sigma**2))

    def update_position(self, fix: PositionFix) -> bool:
        return self._position_update("position", float(fix.t_s), fix.position_m, fix.sigma_m)

    def update_usbl(self, fix: UsblFix) -> bool:
        return self._position_update("usbl", float(fix.t_s), fix.position_m, fix.sigma_m)

    def _scalar_update(self, source: str, t: float, value: float, sigma: float) -> bool:
        if not _finite(t, value, sigma) or sigma <= 0.0:
            return self._reject(source, "nan")
        if self._out_of_order(source, t):
            return self._reject(source, "out_of_order")
        p = self.params
        tol = p.medium_gate_sigmas * sigma
        if source == "depth" and value + tol < p.depth_min_depth_m:
            return self._reject(source, "medium")
        if source == "baro" and value + tol < p.baro_min_height_m:
            return self._reject(source, "medium")
        if not self.initialized:
            return self._reject(source, "uninitialized")
        self.predict_to(t)
        if self._medium_blocked(source):
            return self._reject(source, "medium")
        # h and H of gen.meas_depth / gen.meas_baro: the same subtraction, the same constant H
        z2, wz = float(self.x[2]), float(p.water_z_m)
        h, H = (np.array([wz - z2]), _H_DEPTH) if source == "depth" else (np.array([z2 - wz]), _H_BARO)
        return self._apply(source, t, np.array([value]), h, H, np.array([[sigma * sigma]]))

    def update_depth(self, r: DepthReading) -> bool:
        return self._scalar_update("depth", float(r.t_s), float(r.depth_m), float(r.sigma_m))

    def update_baro(self, r: BaroReading) -> bool:
        return self._scalar_update("baro", float(r.t_s), float(r.altitude_m), float(r.sigma_m))

    # ----- message dispatch
    def process(self, msg: Measurement) -> bool:
        """Feed one message; True if it was used. Messages must come in time order."""
        if isinstance(msg, ImuSample):
            return self.predict_imu(msg)
        if isinstance(msg, AttitudeSample):
            return self.set_attitude(msg)
        if isinstance(msg, PositionFix):
            return self.update_position(msg)
        if isinstance(msg, UsblFix):
            return self.update_usbl(msg)
        if isinstance(msg, DepthReading):
            return self.update_depth(msg)
        if isinstance(msg, BaroReading):
            return self.update_baro(msg)
        raise TypeError(f"not a controllers.measurements message: {type(msg).__name__}")

    def process_all(self, msgs) -> int:
        """Feed a batch (e.g. one control step's drained messages) sorted by time; returns how
        many were used. Within a timestamp: attitude, then IMU, then aiding."""
        msgs = sorted(msgs, key=lambda m: (m.t_s, _ORDER.get(type(m), 2)))
        return sum(self.process(m) for m in msgs)

    # ----- status
    def available(self, source: str, t_s: float | None = None) -> bool:
        """Whether `source` was used within availability_periods of its nominal period."""
        t = self.t_s if t_s is None else t_s
        if t is None:
            return False
        window = self.params.availability_periods / self.params.rate_hz(source)
        return t - self.last_accepted_t_s[source] <= window

    @property
    def dead_reckoning(self) -> bool:
        """No horizontal position source (positioning in air, USBL in water) is available."""
        return not (self.available("position") or self.available("usbl"))

    @property
    def medium(self) -> str:
        """'air', 'water', or 'surface' (the band where neither position source works)."""
        height = self.x[2] - self.params.water_z_m
        if height >= self.params.position_min_height_m:
            return "air"
        if -height >= self.params.usbl_min_depth_m:
            return "water"
        return "surface"

    def relative_target(self, target_m) -> RelativeTarget:
        """The observation's target values (distance, heading error, elevation) from this
        estimate, with their covariance (first-order, position covariance + yaw variance)."""
        return relative_target(
            self.x[P_IDX], self.P[P_IDX, P_IDX], self.yaw, self.params.yaw_sigma_rad**2, target_m
        )

    def status(self) -> dict:
        return {
            "t_s": self.t_s,
            "initialized": self.initialized,
            "medium": self.medium,
            "dead_reckoning": self.dead_reckoning,
            "available": {s: self.available(s) for s in SOURCES},
            "position_sigma_m": np.sqrt(np.diag(self.P)[P_IDX]).tolist(),
            "accepted": dict(self.accepted),
            "rejected": dict(self.rejected),
            "events": dict(self.events),
        }

