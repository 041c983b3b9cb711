"""EKF parameters: units in the names, a default, a min and a max each (PX4 style).

The sensor noise defaults are never typed here: `EkfParams.from_profile` reads them from the one
source, `sim/noise.py` (whose every value states its datasheet). Only the filter's own tuning
(gates, initial uncertainty, availability timeouts) is defined in this file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from sim.noise import TANK as _T
from sim.noise import NoiseProfile, profile

_I = _T.imu


def _p(default: float, lo: float, hi: float, doc: str):
    return field(default=default, metadata={"min": lo, "max": hi, "doc": doc})


@dataclass(frozen=True)
class EkfParams:
    # --- IMU (process noise), from sim.noise.ImuNoise ---
    accel_noise_density_mps2rthz: float = _p(
        _I.accel_noise_density_mps2rthz, 0.0, 10.0, "white noise"
    )
    accel_bias_random_walk_mps3rthz: float = _p(
        _I.accel_bias_random_walk_mps3rthz, 0.0, 10.0, "bias walk"
    )
    accel_turn_on_bias_sigma_mps2: float = _p(
        _I.accel_turn_on_bias_sigma_mps2, 0.0, 10.0, "bias at start"
    )
    imu_rate_hz: float = _p(_I.rate_hz, 1.0, 10000.0, "nominal IMU rate")
    # --- attitude from the autopilot (enters as process noise on the rotation) ---
    attitude_sigma_rad: float = _p(0.0, 0.0, 1.0, "tilt/heading error of the attitude input")
    yaw_sigma_rad: float = _p(0.0, 0.0, math.pi, "yaw 1-sigma used for the heading error")
    # --- sources: rates and the medium limits they work within, from sim.noise ---
    position_rate_hz: float = _p(_T.positioning.rate_hz, 0.01, 1000.0, "air positioning rate")
    position_min_height_m: float = _p(_T.positioning.min_height_m, 0.0, 10.0, "above this height")
    usbl_rate_hz: float = _p(_T.usbl.rate_hz, 0.01, 1000.0, "USBL rate")
    usbl_min_depth_m: float = _p(_T.usbl.min_depth_m, 0.0, 10.0, "USBL works below this depth")
    depth_rate_hz: float = _p(_T.depth.rate_hz, 0.01, 1000.0, "depth sensor rate")
    depth_min_depth_m: float = _p(_T.depth.min_depth_m, 0.0, 10.0, "port wet below this depth")
    baro_rate_hz: float = _p(_T.baro.rate_hz, 0.01, 1000.0, "barometer rate")
    baro_min_height_m: float = _p(_T.baro.min_height_m, 0.0, 10.0, "port dry above this height")
    # --- world ---
    water_z_m: float = _p(0.0, -1e4, 1e4, "water surface height (scenario's water_z)")
    gravity_mps2: float = _p(9.81, 9.7, 9.9, "as MuJoCo and controllers.params use")
    # --- filter tuning (ours) ---
    init_velocity_sigma_mps: float = _p(0.5, 1e-3, 100.0, "velocity 1-sigma at initialisation")
    gate_probability: float = _p(0.9995, 0.5, 1.0 - 1e-12, "chi-square gate, per update")
    medium_gate_sigmas: float = _p(3.0, 0.0, 100.0, "estimate must be this sure of the medium")
    medium_gate_margin_m: float = _p(0.05, 0.0, 10.0, "extra margin for the medium gate")
    gate_reset_count: int = _p(10, 1, 10**6, "consecutive gate rejections before a reset")
    availability_periods: float = _p(3.0, 1.0, 1000.0, "a source is up if seen within N periods")
    max_imu_gap_s: float = _p(0.1, 1e-3, 10.0, "longer IMU gaps are counted")
    profile_name: str = _T.name

    def __post_init__(self):
        for f in fields(self):
            if "min" not in f.metadata:
                continue
            v = getattr(self, f.name)
            if not (math.isfinite(v) and f.metadata["min"] <= v <= f.metadata["max"]):
                raise ValueError(
                    f"EkfParams.{f.name} = {v!r} outside [{f.metadata['min']}, "
                    f"{f.metadata['max']}] ({f.metadata['doc']})"
                )

    @classmethod
    def from_profile(cls, noise: NoiseProfile | str = "tank", **overrides) -> EkfParams:
        """Defaults from a sim.noise profile ("tank", "gnss" or a NoiseProfile); keyword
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
