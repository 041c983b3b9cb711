"""IMU, attitude, positioning, USBL, depth and barometer models, each gated by its medium.

Sampled on control ticks; every rate must divide the control rate (checked at construction).
Noise values and their sources are in controllers/noise.py.
"""

from __future__ import annotations

import math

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
from controllers.noise import NoiseProfile
from controllers.params import GRAVITY_MPS2

_G_W = np.array([0.0, 0.0, -GRAVITY_MPS2])


def _every(rate_hz: float, control_hz: float, what: str) -> int:
    k = control_hz / rate_hz
    if abs(k - round(k)) > 1e-9 or round(k) < 1:
        raise ValueError(
            f"{what} rate {rate_hz} Hz must divide the control rate {control_hz} Hz evenly"
        )
    return int(round(k))


class NavSensors:
    """Produces Measurement messages from ground truth; owns the IMU biases."""

    def __init__(self, noise: NoiseProfile, control_hz: float, water_z: float, rng: np.random.Generator):
        self.noise = noise
        self.water_z = water_z
        self.rng = rng
        self.dt_s = 1.0 / control_hz
        n = noise
        self.k_imu = _every(n.imu.rate_hz, control_hz, "IMU")
        self.k_pos = _every(n.positioning.rate_hz, control_hz, "positioning")
        self.k_usbl = _every(n.usbl.rate_hz, control_hz, "USBL")
        self.k_depth = _every(n.depth.rate_hz, control_hz, "depth sensor")
        self.k_baro = _every(n.baro.rate_hz, control_hz, "barometer")
        self.gyro_bias = n.imu.gyro_turn_on_bias_sigma_radps * rng.standard_normal(3)
        self.accel_bias = n.imu.accel_turn_on_bias_sigma_mps2 * rng.standard_normal(3)

    def sample(
        self,
        tick: int,
        t_s: float,
        pos_w: np.ndarray,
        quat_wxyz: np.ndarray,
        rot_wb: np.ndarray,
        omega_b: np.ndarray,
        acc_w: np.ndarray,  # mean world acceleration over the IMU sample (velocity change / dt)
    ) -> list[Measurement]:
        n, rng = self.noise, self.rng
        out: list[Measurement] = []
        if tick % self.k_imu == 0:
            dt = self.k_imu * self.dt_s
            imu = n.imu
            self.gyro_bias += imu.gyro_bias_random_walk_radps2rthz * math.sqrt(dt) * rng.standard_normal(3)
            self.accel_bias += imu.accel_bias_random_walk_mps3rthz * math.sqrt(dt) * rng.standard_normal(3)
            gyro = omega_b + self.gyro_bias + imu.gyro_noise_density_radpsrthz / math.sqrt(dt) * rng.standard_normal(3)
            f_b = rot_wb.T @ (acc_w - _G_W)
            accel = f_b + self.accel_bias + imu.accel_noise_density_mps2rthz / math.sqrt(dt) * rng.standard_normal(3)
            out.append(ImuSample(t_s, gyro, accel))
            out.append(AttitudeSample(t_s, quat_wxyz.copy()))
        height = pos_w[2] - self.water_z
        if tick % self.k_pos == 0 and height > n.positioning.min_height_m:
            sig = np.asarray(n.positioning.sigma_m)
            out.append(PositionFix(t_s, pos_w + sig * rng.standard_normal(3), sig, n.positioning.source))
        if tick % self.k_usbl == 0 and -height > n.usbl.min_depth_m:
            slant = float(np.linalg.norm(pos_w - np.asarray(n.usbl.transceiver_m)))
            s = n.usbl.sigma_floor_m + n.usbl.sigma_fraction_of_range * slant
            sig = np.full(3, s)
            out.append(UsblFix(t_s, pos_w + sig * rng.standard_normal(3), sig))
        if tick % self.k_depth == 0 and -height > n.depth.min_depth_m:
            out.append(DepthReading(t_s, -height + n.depth.sigma_m * rng.standard_normal(), n.depth.sigma_m))
        if tick % self.k_baro == 0 and height > n.baro.min_height_m:
            out.append(BaroReading(t_s, height + n.baro.sigma_m * rng.standard_normal(), n.baro.sigma_m))
        return out
