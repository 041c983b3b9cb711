"""sim.nav_sensors.NavSensors.sample over a batch of ticks at once.

The kernel returns the per-tick truth of a whole sim.step (time, pose, rotation, body rate,
acceleration); this turns it into the same Measurement messages, in the same order, from the
same random stream as calling NavSensors.sample tick by tick: the draws of all the ticks are
taken in one call (numpy's Generator gives the same numbers for one draw of n as for n draws
of 1), the bias random walks are running sums (np.cumsum adds in the same order as +=), and the
rest is elementwise. The one op not repeated bit for bit is the body-frame specific force,
R^T (a - g), done as one einsum instead of a BLAS product per tick (rounding-level difference).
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
from sim.nav_sensors import _G_W, NavSensors


def sample_batch(nav: NavSensors, rec: np.ndarray, first_tick: int) -> list[Measurement]:
    """Messages of ticks first_tick + 1 ... first_tick + len(rec); rec rows are the kernel's
    per-tick record (sim.fast.loader.REC). Updates nav's IMU biases as the ticks would."""
    n = len(rec)
    if n == 0:
        return []
    nz = nav.noise
    ticks = first_tick + 1 + np.arange(n)
    t = rec[:, 0]
    pos = rec[:, 1:4]
    quat = rec[:, 4:8]
    height = pos[:, 2] - nav.water_z
    imu = ticks % nav.k_imu == 0
    fix = (ticks % nav.k_pos == 0) & (height > nz.positioning.min_height_m)
    usbl = (ticks % nav.k_usbl == 0) & (-height > nz.usbl.min_depth_m)
    depth = (ticks % nav.k_depth == 0) & (-height > nz.depth.min_depth_m)
    baro = (ticks % nav.k_baro == 0) & (height > nz.baro.min_height_m)
    counts = 12 * imu + 3 * fix + 3 * usbl + depth + baro
    ends = np.cumsum(counts)
    z = nav.rng.standard_normal(int(ends[-1]))
    start = ends - counts

    # Everything per message is computed here as arrays; the loop below only builds messages.
    gyro_rows = accel_rows = quat_rows = ()
    if imu.any():
        idx = np.flatnonzero(imu)
        zi = z[start[idx, None] + np.arange(12)]
        dt = nav.k_imu * nav.dt_s
        im = nz.imu
        g_steps = im.gyro_bias_random_walk_radps2rthz * math.sqrt(dt) * zi[:, 0:3]
        a_steps = im.accel_bias_random_walk_mps3rthz * math.sqrt(dt) * zi[:, 3:6]
        g_bias = np.cumsum(np.vstack([nav.gyro_bias[None, :], g_steps]), axis=0)[1:]
        a_bias = np.cumsum(np.vstack([nav.accel_bias[None, :], a_steps]), axis=0)[1:]
        nav.gyro_bias[:] = g_bias[-1]
        nav.accel_bias[:] = a_bias[-1]
        omega = rec[idx, 17:20]
        rot = rec[idx, 8:17].reshape(-1, 3, 3)
        f_b = np.einsum("kji,kj->ki", rot, rec[idx, 20:23] - _G_W)
        gyro = omega + g_bias + im.gyro_noise_density_radpsrthz / math.sqrt(dt) * zi[:, 6:9]
        accel = f_b + a_bias + im.accel_noise_density_mps2rthz / math.sqrt(dt) * zi[:, 9:12]
        gyro_rows, accel_rows, quat_rows = list(gyro), list(accel), list(quat[idx])
    off = start + 12 * imu  # where each tick's position draws begin
    pz, uz, dz, bz = nz.positioning, nz.usbl, nz.depth, nz.baro
    fix_rows = usbl_rows = usbl_sig = ()
    if fix.any():
        i = np.flatnonzero(fix)
        fix_rows = list(pos[i] + np.asarray(pz.sigma_m) * z[off[i, None] + np.arange(3)])
    if usbl.any():
        usbl_sig, usbl_rows = [], []
        for i in np.flatnonzero(usbl).tolist():  # 2 Hz: per fix, exactly as sample() does
            slant = float(np.linalg.norm(pos[i] - np.asarray(uz.transceiver_m)))
            sig = np.full(3, uz.sigma_floor_m + uz.sigma_fraction_of_range * slant)
            o = int(off[i] + 3 * fix[i])
            usbl_sig.append(sig)
            usbl_rows.append(pos[i] + sig * z[o:o + 3])
    off_d = off + 3 * fix + 3 * usbl
    depth_v = -height + dz.sigma_m * z[np.minimum(off_d, len(z) - 1)]
    baro_v = height + bz.sigma_m * z[np.minimum(off_d + depth, len(z) - 1)]

    out: list[Measurement] = []
    tl = t.tolist()
    flags = zip(imu.tolist(), fix.tolist(), usbl.tolist(), depth.tolist(), baro.tolist(),
                strict=True)
    ki = kf = ku = 0
    for i, (f_imu, f_fix, f_usbl, f_depth, f_baro) in enumerate(flags):
        t_s = tl[i]
        if f_imu:
            out.append(ImuSample(t_s, gyro_rows[ki], accel_rows[ki]))
            out.append(AttitudeSample(t_s, quat_rows[ki]))
            ki += 1
        if f_fix:
            out.append(PositionFix(t_s, fix_rows[kf], np.asarray(pz.sigma_m), pz.source))
            kf += 1
        if f_usbl:
            out.append(UsblFix(t_s, usbl_rows[ku], usbl_sig[ku]))
            ku += 1
        if f_depth:
            out.append(DepthReading(t_s, depth_v[i], dz.sigma_m))
        if f_baro:
            out.append(BaroReading(t_s, baro_v[i], bz.sigma_m))
    return out
