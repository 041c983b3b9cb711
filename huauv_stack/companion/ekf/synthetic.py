"""Synthetic flights for testing and benchmarking the EKF without the simulator.

A smooth air -> water -> air route (cosine-blended segments between waypoints, a quadrotor's
attitude that tilts its thrust axis along the commanded acceleration, a slow yaw sweep), sampled
into the same `controllers.measurements` messages the simulator produces, with noise and rates drawn from
a `controllers.noise` profile: IMU white noise and bias random walk at the IMU rate, a turn-on bias,
positioning in air above its minimum height, USBL below its minimum depth with its sigma growing
with slant range, depth and barometer in their media. The truth is integrated with the same
interval convention the filter uses (each IMU sample's force acts over the interval that ends at
its timestamp), so any inconsistency a test finds is the filter's, not the generator's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.measurements import (
    AttitudeSample,
    BaroReading,
    DepthReading,
    ImuSample,
    Measurement,
    PositionFix,
    UsblFix,
)
from controllers.noise import NoiseProfile, profile

GRAVITY_MPS2 = 9.81

# (waypoint, seconds to reach it from the previous one); the first entry is the start.
AIR_WATER_AIR = (
    ((0.0, 0.0, 2.5), 0.0),
    ((0.0, 0.0, 2.5), 2.0),  # hover
    ((1.8, -1.2, 1.0), 6.0),
    ((2.4, -1.6, -0.6), 5.0),  # through the surface
    ((3.6, -2.4, -1.0), 5.0),
    ((3.6, -2.4, -1.0), 2.0),  # hold at the underwater target
    ((2.4, -1.6, -0.4), 5.0),
    ((1.8, -1.2, 1.0), 5.0),  # back out
    ((0.0, 0.0, 2.5), 6.0),
)


@dataclass
class SyntheticFlight:
    t_s: np.ndarray  # (K,) IMU sample times
    truth: np.ndarray  # (K, 9) position, velocity, accelerometer bias at those times
    quat_wxyz: np.ndarray  # (K, 4)
    messages: list[Measurement]  # time-sorted
    water_z: float

    def truth_at(self, t_s: float) -> np.ndarray:
        k = int(np.searchsorted(self.t_s, t_s - 1e-9))
        return self.truth[min(k, len(self.t_s) - 1)]


def _route_accel(route, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration of the cosine-blended route at times t."""
    pts = np.array([w for w, _ in route], float)
    durs = np.array([d for _, d in route], float)
    ends = np.cumsum(durs)
    p = np.repeat(pts[-1][None], len(t), 0)
    v = np.zeros((len(t), 3))
    a = np.zeros((len(t), 3))
    for i in range(1, len(route)):
        t0, T = ends[i - 1], durs[i]
        m = (t >= t0) & (t < t0 + T)
        tau = (t[m] - t0) / T
        d = pts[i] - pts[i - 1]
        s = 0.5 * (1 - np.cos(np.pi * tau))
        ds = 0.5 * np.pi / T * np.sin(np.pi * tau)
        dds = 0.5 * (np.pi / T) ** 2 * np.cos(np.pi * tau)
        p[m] = pts[i - 1] + s[:, None] * d
        v[m] = ds[:, None] * d
        a[m] = dds[:, None] * d
    return p, v, a


def _rot_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (K, 3, 3) -> unit quaternions (K, 4), w >= 0 (Shepperd, w branch)."""
    w = 0.5 * np.sqrt(np.maximum(1.0 + R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2], 1e-12))
    x = (R[:, 2, 1] - R[:, 1, 2]) / (4 * w)
    y = (R[:, 0, 2] - R[:, 2, 0]) / (4 * w)
    z = (R[:, 1, 0] - R[:, 0, 1]) / (4 * w)
    q = np.stack([w, x, y, z], 1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _attitudes(a_w: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Body -> world rotations whose z axis is the thrust direction for acceleration a_w."""
    zb = a_w + np.array([0.0, 0.0, GRAVITY_MPS2])
    zb /= np.linalg.norm(zb, axis=1, keepdims=True)
    xc = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], 1)
    yb = np.cross(zb, xc)
    yb /= np.linalg.norm(yb, axis=1, keepdims=True)
    xb = np.cross(yb, zb)
    return np.stack([xb, yb, zb], 2)


def synthetic_flight(
    seed: int,
    noise: NoiseProfile | str = "tank",
    route=AIR_WATER_AIR,
    water_z: float = 0.0,
    dropout_s: tuple[float, float] | None = None,
) -> SyntheticFlight:
    """One seeded flight. dropout_s = (t0, t1): every aiding source (positioning, USBL, depth,
    barometer) silent over [t0, t1)."""
    n = profile(noise) if isinstance(noise, str) else noise
    rng = np.random.default_rng(seed)
    dt = 1.0 / n.imu.rate_hz
    duration = float(sum(d for _, d in route))
    K = int(round(duration / dt)) + 1
    t = np.arange(K) * dt
    _, _, a_mid = _route_accel(route, t - 0.5 * dt)  # force over (t_{k-1}, t_k]
    a_mid[0] = 0.0
    yaw = 0.6 * np.sin(2 * np.pi * t / 25.0)
    R = _attitudes(a_mid, yaw)
    quat = _rot_to_quat(R)

    p0, _, _ = _route_accel(route, t[:1])
    pos = np.zeros((K, 3))
    vel = np.zeros((K, 3))
    pos[0] = p0[0]
    for k in range(1, K):
        vel[k] = vel[k - 1] + a_mid[k] * dt
        pos[k] = pos[k - 1] + vel[k - 1] * dt + 0.5 * a_mid[k] * dt * dt

    imu = n.imu
    bias = np.zeros((K, 3))
    bias[0] = imu.accel_turn_on_bias_sigma_mps2 * rng.standard_normal(3)
    steps = imu.accel_bias_random_walk_mps3rthz * math.sqrt(dt) * rng.standard_normal((K - 1, 3))
    bias[1:] = bias[0] + np.cumsum(steps, 0)
    f_true = np.einsum("kji,kj->ki", R, a_mid + np.array([0.0, 0.0, GRAVITY_MPS2]))
    # Sample k's force acts over (t_{k-1}, t_k], with the bias the filter's state holds then.
    b_used = np.vstack([bias[:1], bias[:-1]])
    accel = f_true + b_used + imu.accel_noise_density_mps2rthz / math.sqrt(dt) * (
        rng.standard_normal((K, 3))
    )
    gyro = imu.gyro_noise_density_radpsrthz / math.sqrt(dt) * rng.standard_normal((K, 3))

    msgs: list[Measurement] = []
    for k in range(K):
        msgs.append(AttitudeSample(float(t[k]), quat[k].copy()))
        msgs.append(ImuSample(float(t[k]), gyro[k].copy(), accel[k].copy()))

    def due(rate):
        every = int(round(n.imu.rate_hz / rate))
        if abs(n.imu.rate_hz / rate - every) > 1e-9:
            raise ValueError(f"rate {rate} Hz must divide the IMU rate {n.imu.rate_hz} Hz")
        return range(0, K, every)

    def silent(k):
        return dropout_s is not None and dropout_s[0] <= t[k] < dropout_s[1]

    height = pos[:, 2] - water_z
    sig_pos = np.asarray(n.positioning.sigma_m, float)
    for k in due(n.positioning.rate_hz):
        if height[k] > n.positioning.min_height_m and not silent(k):
            z = pos[k] + sig_pos * rng.standard_normal(3)
            msgs.append(PositionFix(float(t[k]), z, sig_pos.copy(), n.positioning.source))
    xdcr = np.asarray(n.usbl.transceiver_m, float)
    for k in due(n.usbl.rate_hz):
        if -height[k] > n.usbl.min_depth_m and not silent(k):
            slant = float(np.linalg.norm(pos[k] - xdcr))
            s = np.full(3, n.usbl.sigma_floor_m + n.usbl.sigma_fraction_of_range * slant)
            msgs.append(UsblFix(float(t[k]), pos[k] + s * rng.standard_normal(3), s))
    for k in due(n.depth.rate_hz):
        if -height[k] > n.depth.min_depth_m and not silent(k):
            d = -height[k] + n.depth.sigma_m * rng.standard_normal()
            msgs.append(DepthReading(float(t[k]), float(d), n.depth.sigma_m))
    for k in due(n.baro.rate_hz):
        if height[k] > n.baro.min_height_m and not silent(k):
            b = height[k] + n.baro.sigma_m * rng.standard_normal()
            msgs.append(BaroReading(float(t[k]), float(b), n.baro.sigma_m))

    order = {AttitudeSample: 0, ImuSample: 1}
    msgs.sort(key=lambda m: (m.t_s, order.get(type(m), 2)))
    truth = np.hstack([pos, vel, bias])
    return SyntheticFlight(t, truth, quat, msgs, water_z)


@dataclass
class Trace:
    """The filter's estimate after each IMU step, and every update's innovation."""

    t_s: np.ndarray  # (N,)
    x: np.ndarray  # (N, 9)
    P: np.ndarray  # (N, 9, 9)
    truth: np.ndarray  # (N, 9)
    nis: dict[str, list[tuple[float, float, bool]]]  # source -> [(t, d2, accepted)]

    @property
    def error(self) -> np.ndarray:
        return self.x - self.truth

    def nees(self, idx=slice(0, 9)) -> np.ndarray:
        e = self.error[:, idx]
        P = self.P[:, idx, idx]
        return np.einsum("ki,ki->k", e, np.linalg.solve(P, e[..., None])[..., 0])


def run_filter(flight: SyntheticFlight, ekf) -> Trace:
    """Feed a flight's messages to `ekf` (a RelativeEkf) and record it after each IMU step."""
    from huauv_stack.companion.ekf.filter import SOURCES

    ts, xs, Ps, truth = [], [], [], []
    nis: dict[str, list[tuple[float, float, bool]]] = {s: [] for s in SOURCES}
    k = 0
    for m in flight.messages:
        used = ekf.process(m)
        if isinstance(m, ImuSample):
            while flight.t_s[k] < m.t_s - 1e-12:
                k += 1
            if used:
                ts.append(m.t_s)
                xs.append(ekf.x.copy())
                Ps.append(ekf.P.copy())
                truth.append(flight.truth[k])
        elif not isinstance(m, AttitudeSample):
            src = {PositionFix: "position", UsblFix: "usbl", DepthReading: "depth",
                   BaroReading: "baro"}[type(m)]
            inn = ekf.innovations.get(src)
            if inn is not None and inn.t_s == m.t_s:
                nis[src].append((m.t_s, inn.d2, inn.accepted))
    return Trace(np.array(ts), np.array(xs), np.array(Ps), np.array(truth), nis)
