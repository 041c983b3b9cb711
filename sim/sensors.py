"""Range sensors (LIDAR, forward-looking sonar) by MuJoCo ray casting, and the other sensors.

LIDAR: Hokuyo UST-10LX class, 1081 beams over 270 deg (0.25 deg), 10 m, in the body x-y plane
at the `lidar` site. Works only in air; a beam that would hit below the water surface returns
nothing (near-infrared does not return from calm water or through it).
Sonar: forward-looking, 256 beams over 90 deg azimuth x 15 deg elevation, 1000 bins to 20 m.
Each beam is cast as SONAR_ELEV_RAYS rays across its elevation aperture; each hit adds
cos(incidence) (time-varied gain assumed to cancel spreading loss) to the hit's range bin, the
bins get speckle, and the beam's range is the strongest bin, as the paper does. Works only
underwater; the calm surface gives no backscatter at the sonar's grazing angles.
"No return" is NaN in raw scans. All ranges are from the sensor origin, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from controllers.beams import (  # noqa: F401  (re-exported: the geometry lives in the pure module)
    LIDAR_BEAMS,
    LIDAR_FOV_DEG,
    LIDAR_OBS_IDX,
    N_RANGES,
    SONAR_BEAMS,
    SONAR_BINS,
    SONAR_ELEV_DEG,
    SONAR_ELEV_RAYS,
    SONAR_FOV_DEG,
    SONAR_OBS_IDX,
    beam_angles_rad,
    reduce_to_obs,
)
from controllers.noise import RangeNoise
from sim.model import RAY_GROUPS


def _planar_dirs(n: int, fov_deg: float) -> np.ndarray:
    a = np.radians(np.linspace(-fov_deg / 2, fov_deg / 2, n))
    return np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1)


def _sonar_dirs(n: int) -> np.ndarray:
    """(n * SONAR_ELEV_RAYS, 3) body-frame unit rays, beam-major."""
    az = np.radians(np.linspace(-SONAR_FOV_DEG / 2, SONAR_FOV_DEG / 2, SONAR_BEAMS))
    el = np.radians(np.linspace(-SONAR_ELEV_DEG / 2, SONAR_ELEV_DEG / 2, SONAR_ELEV_RAYS))
    A, E = np.meshgrid(az, el, indexing="ij")
    d = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], axis=-1)
    return d.reshape(-1, 3) if n == SONAR_BEAMS else d[SONAR_OBS_IDX].reshape(-1, 3)


@dataclass
class _RayBuffers:
    dirs_body: np.ndarray
    vec: np.ndarray
    dist: np.ndarray
    geomid: np.ndarray
    normal: np.ndarray

    @classmethod
    def make(cls, dirs_body: np.ndarray) -> _RayBuffers:
        n = len(dirs_body)
        return cls(
            dirs_body=np.ascontiguousarray(dirs_body),
            vec=np.zeros(3 * n),
            dist=np.zeros(n),
            geomid=np.zeros(n, dtype=np.int32),
            normal=np.zeros(3 * n),
        )


# The sonar head sits on a tilt unit that keeps it level (roll and pitch stabilised from the
# autopilot's attitude, as ROV sonar heads on pan-tilt units are): its beams fan out in the
# horizontal plane of the vehicle's heading whatever the lean, so while the trimmed-heavy
# vehicle leans up to 25 deg to swim (controllers.params) the 20 ranges still look ahead.
SONAR_LEVELLED = True


def level_rotation(rot: np.ndarray) -> np.ndarray:
    """The heading-only rotation Rz(yaw) of a body->world rotation (ZYX yaw, atan2(R10, R00))."""
    yaw = math.atan2(float(rot[1, 0]), float(rot[0, 0]))
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class RangeSensors:
    """LIDAR and sonar on one vehicle body. Reuses ray buffers: no allocation per scan
    beyond the outputs."""

    def __init__(self, model: mujoco.MjModel, noise: RangeNoise, body_id: int, water_z: float):
        self.m = model
        self.noise = noise
        self.body_id = body_id
        self.water_z = water_z
        self.lidar_site = model.site("lidar").id
        self.sonar_site = model.site("sonar").id
        full = _planar_dirs(LIDAR_BEAMS, LIDAR_FOV_DEG)
        self._lidar_full = _RayBuffers.make(full)
        self._lidar_obs = _RayBuffers.make(full[LIDAR_OBS_IDX])
        self._sonar_full = _RayBuffers.make(_sonar_dirs(SONAR_BEAMS))
        self._sonar_obs = _RayBuffers.make(_sonar_dirs(N_RANGES))

    # -- ray casting ---------------------------------------------------------------------
    def _cast(self, d: mujoco.MjData, site: int, buf: _RayBuffers, cutoff: float, normals: bool,
              levelled: bool = False):
        origin = d.site_xpos[site]
        rot = d.site_xmat[site].reshape(3, 3)
        if levelled:
            rot = level_rotation(rot)
        buf.vec[:] = (buf.dirs_body @ rot.T).ravel()
        mujoco.mj_multiRay(
            self.m, d, origin, buf.vec, RAY_GROUPS, 1, self.body_id, buf.geomid, buf.dist,
            buf.normal if normals else None, len(buf.dist), cutoff,
        )
        r = buf.dist.copy()
        r[buf.geomid < 0] = np.nan
        r[r > cutoff] = np.nan
        return origin.copy(), buf.vec.reshape(-1, 3), r

    def _surface_dropout(self, z: float, r: np.ndarray, rng: np.random.Generator) -> None:
        n = self.noise
        if abs(z - self.water_z) < n.surface_band_m:
            r[rng.random(r.shape) < n.surface_dropout_prob] = np.nan

    def lidar(self, d: mujoco.MjData, rng: np.random.Generator, full: bool = True) -> np.ndarray:
        """Ranges (m) of the full 1081-beam scan, or of the 20 observation beams; NaN = none."""
        buf = self._lidar_full if full else self._lidar_obs
        origin, vec, r = self._cast(d, self.lidar_site, buf, self.noise.lidar_max_range_m, False)
        if origin[2] <= self.water_z:
            return np.full(len(r), np.nan)
        hit_z = origin[2] + vec[:, 2] * np.nan_to_num(r, nan=0.0)
        r[hit_z < self.water_z] = np.nan
        r += self.noise.lidar_sigma_m * rng.standard_normal(r.shape)
        self._surface_dropout(origin[2], r, rng)
        return np.clip(r, 0.0, self.noise.lidar_max_range_m)

    def sonar(
        self, d: mujoco.MjData, rng: np.random.Generator, full: bool = True, image: bool = False
    ):
        """Per-beam range (m) from the strongest bin, (256,) or (20,); NaN = no return.
        With image=True also returns the (beams, 1000) intensity image."""
        buf = self._sonar_full if full else self._sonar_obs
        max_r = self.noise.sonar_max_range_m
        origin, vec, r = self._cast(d, self.sonar_site, buf, max_r, True, SONAR_LEVELLED)
        nb = len(r) // SONAR_ELEV_RAYS
        if origin[2] >= self.water_z:
            out = np.full(nb, np.nan)
            return (out, np.zeros((nb, SONAR_BINS))) if image else out
        hit = ~np.isnan(r)
        hit_z = origin[2] + vec[:, 2] * np.nan_to_num(r, nan=0.0)
        hit &= hit_z < self.water_z
        normal = buf.normal.reshape(-1, 3)
        strength = np.abs(np.einsum("ij,ij->i", normal, vec)) * hit
        bin_width = max_r / SONAR_BINS
        bins = np.minimum(np.nan_to_num(r, nan=0.0) / bin_width, SONAR_BINS - 1).astype(int)
        beam = np.repeat(np.arange(nb), SONAR_ELEV_RAYS)
        speckle = self.noise.sonar_speckle
        if image:
            img = 0.02 * rng.rayleigh(1.0, (nb, SONAR_BINS))
            np.add.at(img, (beam[hit], bins[hit]), strength[hit])
            img[beam[hit], bins[hit]] *= 1.0 + speckle * rng.standard_normal(int(hit.sum()))
            best = img.argmax(axis=1)
            ranges = (best + 0.5) * bin_width
            ranges[img.max(axis=1) < 0.1] = np.nan
            self._surface_dropout(origin[2], ranges, rng)
            return ranges, img
        # Fast path: only the bins that hold a return can win against the ~0.02 noise floor.
        s = strength * (1.0 + speckle * rng.standard_normal(len(strength)))
        s = s.reshape(nb, SONAR_ELEV_RAYS)
        b = bins.reshape(nb, SONAR_ELEV_RAYS)
        # Sum returns that fall in the same bin of one beam (as the image does).
        same = b[:, :, None] == b[:, None, :]
        total = (same * s[:, None, :]).sum(axis=2)
        k = total.argmax(axis=1)
        ranges = (b[np.arange(nb), k] + 0.5) * bin_width
        ranges[total[np.arange(nb), k] < 0.1] = np.nan
        self._surface_dropout(origin[2], ranges, rng)
        return ranges


__all__ = ["RangeSensors", "reduce_to_obs", "beam_angles_rad"]
