"""Beam geometry of the LIDAR and the sonar and the reduction to the observation's 20 ranges.

Pure numpy (no mujoco): the companion-side navigator and the BBA use it on the vehicle.
"""

from __future__ import annotations

import numpy as np

LIDAR_BEAMS = 1081
LIDAR_FOV_DEG = 270.0
SONAR_BEAMS = 256
SONAR_BINS = 1000
SONAR_FOV_DEG = 90.0
SONAR_ELEV_DEG = 15.0
SONAR_ELEV_RAYS = 5
N_RANGES = 20  # ranges in the observation
RANGE_MAX_M = 10.0  # the observation's range ceiling (the LIDAR's 10 m; sonar ranges are clipped to it)
# The observation's 20 LIDAR beams: 13.5 deg apart (every 54th of 1081), symmetric about ahead.
LIDAR_OBS_IDX = 27 + 54 * np.arange(N_RANGES)
SONAR_OBS_IDX = np.round(np.linspace(0, SONAR_BEAMS - 1, N_RANGES)).astype(int)


def reduce_to_obs(ranges: np.ndarray, max_range_m: float) -> np.ndarray:
    """The observation's 20 ranges: a full 1081 LIDAR or 256 sonar scan reduced to the 20 beams
    the paper uses (20 already-reduced beams pass through); no return reads max range."""
    if len(ranges) == LIDAR_BEAMS:
        ranges = ranges[LIDAR_OBS_IDX]
    elif len(ranges) == SONAR_BEAMS:
        ranges = ranges[SONAR_OBS_IDX]
    elif len(ranges) != N_RANGES:
        raise ValueError(f"expected 1081, 256 or 20 ranges, got {len(ranges)}")
    return np.nan_to_num(np.minimum(ranges, max_range_m), nan=max_range_m)


def beam_angles_rad(kind: str) -> np.ndarray:
    """Body-frame azimuth of each of the 20 observation beams (for plots and the BBA)."""
    if kind == "lidar":
        return np.radians(np.linspace(-LIDAR_FOV_DEG / 2, LIDAR_FOV_DEG / 2, LIDAR_BEAMS))[LIDAR_OBS_IDX]
    return np.radians(np.linspace(-SONAR_FOV_DEG / 2, SONAR_FOV_DEG / 2, SONAR_BEAMS))[SONAR_OBS_IDX]
