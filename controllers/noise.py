"""Sensor noise and rate profiles, one source for the sim's sensors and the EKF's defaults.

Each value states its source. Rates must divide the control rate (100 Hz by default) evenly;
the sim checks and names the sensor when one does not.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace


@dataclass(frozen=True)
class ImuNoise:
    # ADIS16448 figures as used by RotorS's default IMU plugin (rotors_gazebo_plugins, gazebo_imu_plugin.h).
    gyro_noise_density_radpsrthz: float = 0.0003394
    gyro_bias_random_walk_radps2rthz: float = 3.8785e-5
    gyro_turn_on_bias_sigma_radps: float = 0.0087
    accel_noise_density_mps2rthz: float = 0.004
    accel_bias_random_walk_mps3rthz: float = 0.006
    accel_turn_on_bias_sigma_mps2: float = 0.1960
    # Delivered at the control rate (100 Hz by default), as PX4's EKF2 downsamples its IMU to
    # 100 Hz for prediction; must divide the control rate.
    rate_hz: float = 100.0


@dataclass(frozen=True)
class PositioningNoise:
    """Position source in air."""

    source: str = "tank"
    # Tank profile: UWB / motion-capture class indoor positioning, 2 cm 1-sigma at 10 Hz
    # (e.g. Marvelmind Indoor GPS datasheet: +-2 cm). GNSS profile: consumer GNSS, about
    # 1.5 m horizontal, 3 m vertical 1-sigma at 5 Hz (u-blox M8 datasheet CEP 2.5 m).
    sigma_m: tuple[float, float, float] = (0.02, 0.02, 0.02)
    rate_hz: float = 10.0
    # The antenna / markers work only above this height over the water surface.
    min_height_m: float = 0.10


@dataclass(frozen=True)
class UsblNoise:
    # Water Linked Underwater GPS / Blueprint SeaTrac class: about 1 % of slant range plus a floor.
    sigma_floor_m: float = 0.03
    sigma_fraction_of_range: float = 0.01
    rate_hz: float = 2.0
    # Transceiver position (world), hung at the tank wall below the surface.
    transceiver_m: tuple[float, float, float] = (-4.8, 0.0, -0.3)
    # Surface multipath: no fix when the vehicle is shallower than this.
    min_depth_m: float = 0.10


@dataclass(frozen=True)
class DepthNoise:
    # Blue Robotics Bar30 (MS5837-30BA): 2 mm resolution; 5 mm 1-sigma with wave/flow noise.
    sigma_m: float = 0.005
    rate_hz: float = 50.0
    min_depth_m: float = 0.02  # the port must be wet to read depth


@dataclass(frozen=True)
class BaroNoise:
    # MS5611 class barometer: about 0.1 m altitude noise at 50 Hz in still air.
    sigma_m: float = 0.10
    rate_hz: float = 50.0
    min_height_m: float = 0.05  # flooded port below this


@dataclass(frozen=True)
class RangeNoise:
    # Hokuyo UST-10LX: accuracy +-40 mm (taken as 2-sigma), 10 m, 270 deg, 0.25 deg, 40 Hz.
    lidar_sigma_m: float = 0.02
    lidar_max_range_m: float = 10.0
    # Forward-looking sonar (Oculus M750d class): 1000 bins over 20 m = 2 cm bins, speckle.
    sonar_speckle: float = 0.15  # relative intensity noise per bin
    sonar_max_range_m: float = 20.0
    # Near the surface (band around z = water) both sensors drop beams (spray, bubbles, multipath).
    surface_band_m: float = 0.15
    surface_dropout_prob: float = 0.3


@dataclass(frozen=True)
class NoiseProfile:
    name: str = "tank"
    imu: ImuNoise = field(default_factory=ImuNoise)
    positioning: PositioningNoise = field(default_factory=PositioningNoise)
    usbl: UsblNoise = field(default_factory=UsblNoise)
    depth: DepthNoise = field(default_factory=DepthNoise)
    baro: BaroNoise = field(default_factory=BaroNoise)
    ranges: RangeNoise = field(default_factory=RangeNoise)


TANK = NoiseProfile()
GNSS = replace(
    TANK,
    name="gnss",
    positioning=PositioningNoise(source="gnss", sigma_m=(1.5, 1.5, 3.0), rate_hz=5.0),
)
PROFILES = {"tank": TANK, "gnss": GNSS}


def profile(name: str) -> NoiseProfile:
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(f"unknown noise profile {name!r}; choose one of {sorted(PROFILES)}") from None
