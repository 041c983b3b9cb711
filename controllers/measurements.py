"""Sensor measurement messages. Pure numpy (no mujoco), so the companion-side EKF imports them.

Frames: world ENU-like, z up, origin at the tank centre on the water surface plane's x-y origin;
body FLU. Every message carries the sim (or vehicle) time it was taken, in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ImuSample:
    t_s: float
    gyro_radps: np.ndarray  # (3,) body angular rate, with bias and noise
    accel_mps2: np.ndarray  # (3,) body specific force (reads +g up at rest), with bias and noise


@dataclass(frozen=True)
class AttitudeSample:
    """The autopilot's attitude estimate, as a real flight controller reports it."""

    t_s: float
    quat_wxyz: np.ndarray  # (4,) body -> world


@dataclass(frozen=True)
class PositionFix:
    """Positioning in air (motion capture / UWB in a tank, or GNSS outdoors)."""

    t_s: float
    position_m: np.ndarray  # (3,) world
    sigma_m: np.ndarray  # (3,) 1-sigma per axis, as the source reports it
    source: str  # "tank" or "gnss"


@dataclass(frozen=True)
class UsblFix:
    """Underwater acoustic positioning (USBL): error grows with slant range to the transceiver."""

    t_s: float
    position_m: np.ndarray  # (3,) world
    sigma_m: np.ndarray  # (3,)


@dataclass(frozen=True)
class DepthReading:
    """Pressure depth sensor: depth below the water surface, positive down."""

    t_s: float
    depth_m: float
    sigma_m: float


@dataclass(frozen=True)
class BaroReading:
    """Barometric altitude above the water surface plane, in air."""

    t_s: float
    altitude_m: float
    sigma_m: float


Measurement = ImuSample | AttitudeSample | PositionFix | UsblFix | DepthReading | BaroReading
