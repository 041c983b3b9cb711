"""EKF parameters: each declared with controllers.parameters.param (unit, default, min, max).

The sensor noise defaults are never typed here: `EkfParams.from_profile` reads them from the one
source, `controllers/noise.py` (whose every value states its datasheet). Only the filter's own tuning
(gates, initial uncertainty, availability timeouts) is defined in this file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controllers.noise import TANK as _T
from controllers.noise import NoiseProfile, profile
from controllers.parameters import param, validate

_I = _T.imu


@dataclass(frozen=True)
class EkfParams:
    # --- IMU (process noise), from controllers.noise.ImuNoise ---
    accel_noise_density_mps2rthz: float = param(
        _I.accel_noise_density_mps2rthz, "m/s^2/sqrt(Hz)", 0.0, 10.0, "white noise")
    accel_bias_random_walk_mps3rthz: float = param(
        _I.accel_bias_random_walk_mps3rthz, "m/s^3/sqrt(Hz)", 0.0, 10.0, "bias walk")
    accel_turn_on_bias_sigma_mps2: float = param(_I.accel_turn_on_bias_sigma_mps2, "m/s^2", 0.0, 10.0, "bias at start")
    imu_rate_hz: float = param(_I.rate_hz, "Hz", 1.0, 10000.0, "nominal IMU rate")
    # --- attitude from the autopilot (enters as process noise on the rotation) ---
    attitude_sigma_rad: float = param(0.0, "rad", 0.0, 1.0, "tilt/heading error of the attitude input")
    yaw_sigma_rad: float = param(0.0, "rad", 0.0, math.pi, "yaw 1-sigma used for the heading error")
    # --- sources: rates and the medium limits they work within, from controllers.noise ---
    position_rate_hz: float = param(_T.positioning.rate_hz, "Hz", 0.01, 1000.0, "air positioning rate")
    position_min_height_m: float = param(_T.positioning.min_height_m, "m", 0.0, 10.0, "above this height")
    usbl_rate_hz: float = param(_T.usbl.rate_hz, "Hz", 0.01, 1000.0, "USBL rate")
    usbl_min_depth_m: float = param(_T.usbl.min_depth_m, "m", 0.0, 10.0, "USBL works below this depth")
    depth_rate_hz: float = param(_T.depth.rate_hz, "Hz", 0.01, 1000.0, "depth sensor rate")
    depth_min_depth_m: float = param(_T.depth.min_depth_m, "m", 0.0, 10.0, "port wet below this depth")
    baro_rate_hz: float = param(_T.baro.rate_hz, "Hz", 0.01, 1000.0, "barometer rate")
    baro_min_height_m: float = param(_T.baro.min_height_m, "m", 0.0, 10.0, "port dry above this height")
    # --- world ---
    water_z_m: float = param(0.0, "m", -1e4, 1e4, "water surface height (scenario's water_z)")
    gravity_mps2: float = param(9.81, "m/s^2", 9.7, 9.9, "as MuJoCo and controllers.params use")
    # --- filter tuning (ours) ---
    init_velocity_sigma_mps: float = param(0.5, "m/s", 1e-3, 100.0, "velocity 1-sigma at initialisation")
    gate_probability: float = param(0.9995, "1", 0.5, 1.0 - 1e-12, "chi-square gate, per update")
    medium_gate_sigmas: float = param(3.0, "sigma", 0.0, 100.0, "estimate must be this sure of the medium")
    medium_gate_margin_m: float = param(0.05, "m", 0.0, 10.0, "extra margin for the medium gate")
    gate_reset_count: int = param(10, "count", 1, 10**6, "consecutive gate rejections before a reset")
    availability_periods: float = param(3.0, "periods", 1.0, 1000.0, "a source is up if seen within N periods")
    max_imu_gap_s: float = param(0.1, "s", 1e-3, 10.0, "longer IMU gaps are counted")
    profile_name: str = _T.name

    def __post_init__(self):
        validate(self)

    @classmethod
    def from_profile(cls, noise: NoiseProfile | str = "tank", **overrides) -> EkfParams:
        """Defaults from a controllers.noise profile ("tank", "gnss" or a NoiseProfile); keyword
        arguments override single fields (e.g. water_z_m from the scenario)."""
        n = profile(noise) if isinstance(noise, str) else noise
        values = dict(
            accel_noise_density_mps2rthz=n.imu.accel_noise_density_mps2rthz,
            accel_bias_random_walk_mps3rthz=n.imu.accel_bias_random_walk_mps3rthz,
            accel_turn_on_bias_sigma_mps2=n.imu.accel_turn_on_bias_sigma_mps2,
            imu_rate_hz=n.imu.rate_hz,
            position_rate_hz=n.positioning.rate_hz,
            position_min_height_m=n.positioning.min_height_m,
            usbl_rate_hz=n.usbl.rate_hz,
            usbl_min_depth_m=n.usbl.min_depth_m,
            depth_rate_hz=n.depth.rate_hz,
            depth_min_depth_m=n.depth.min_depth_m,
            baro_rate_hz=n.baro.rate_hz,
            baro_min_height_m=n.baro.min_height_m,
            profile_name=n.name,
        )
        values.update(overrides)
        return cls(**values)

    def rate_hz(self, source: str) -> float:
        return {
            "position": self.position_rate_hz,
            "usbl": self.usbl_rate_hz,
            "depth": self.depth_rate_hz,
            "baro": self.baro_rate_hz,
            "imu": self.imu_rate_hz,
        }[source]
