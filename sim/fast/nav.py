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

# Batches up to this many ticks go through the per-tick form below; longer ones through the
# array form (numpy's per-call cost pays off there). Both give the same messages bit for bit.
SCALAR_MAX_TICKS = 24


def _constants(nav: NavSensors) -> tuple:
    """What sample_batch needs of nav's noise profile, computed once per NavSensors (with the
    same Python expressions as the array form, so the same floats)."""
    c = nav.__dict__.get("_batch_constants")
    if c is not None and c[0] is nav.noise:
        return c[1]
    nz = nav.noise
    im = nz.imu
    dt = nav.k_imu * nav.dt_s
    pz = nz.positioning
    k = (nav.k_imu, nav.k_pos, nav.k_usbl, nav.k_depth, nav.k_baro,
         pz.min_height_m, nz.usbl.min_depth_m, nz.depth.min_depth_m, nz.baro.min_height_m,
         im.gyro_bias_random_walk_radps2rthz * math.sqrt(dt),
         im.accel_bias_random_walk_mps3rthz * math.sqrt(dt),
         im.gyro_noise_density_radpsrthz / math.sqrt(dt),
         im.accel_noise_density_mps2rthz / math.sqrt(dt),
         tuple(float(v) for v in np.asarray(pz.sigma_m)))
    nav.__dict__["_batch_constants"] = (nz, k)
    return k


def sample_batch(nav: NavSensors, rec: np.ndarray, first_tick: int) -> list[Measurement]:
    """Messages of ticks first_tick + 1 ... first_tick + len(rec); rec rows are the kernel's
    per-tick record (sim.fast.loader.REC). Updates nav's IMU biases as the ticks would.

    Short batches (the SITL's 2-tick steps) are done per tick on Python floats: the same IEEE
    operations, in the same order, on the same draws as sample_batch_arrays (one
    standard_normal call for the batch, the bias walks as running sums, R^T (a - g) by the
    same einsum on the same rows), without its ~40 numpy calls per batch."""
    n = len(rec)
    if n == 0:
        return []
    if n > SCALAR_MAX_TICKS:
        return sample_batch_arrays(nav, rec, first_tick)
    (k_imu, k_pos, k_usbl, k_depth, k_baro, pos_min, usbl_min, depth_min, baro_min,
     cgw, caw, cgn, can, (s0, s1, s2)) = _constants(nav)
    rows = rec.tolist()
    wz = nav.water_z
    flags = []
    imu_idx = []
    total = 0
    tick = first_tick
    for i in range(n):
        tick += 1
        h = rows[i][3] - wz
        f_imu = tick % k_imu == 0
        f_fix = tick % k_pos == 0 and h > pos_min
        f_usbl = tick % k_usbl == 0 and -h > usbl_min
        f_depth = tick % k_depth == 0 and -h > depth_min
        f_baro = tick % k_baro == 0 and h > baro_min
        if f_imu:
            imu_idx.append(i)
            total += 12
        total += 3 * f_fix + 3 * f_usbl + f_depth + f_baro
        flags.append((h, f_imu, f_fix, f_usbl, f_depth, f_baro))
    za = nav.rng.standard_normal(total)
    z = za.tolist()
    nz = nav.noise
    pz, uz, dz, bz = nz.positioning, nz.usbl, nz.depth, nz.baro
    if imu_idx:
        idx = np.array(imu_idx, dtype=np.intp)
        rot = rec[idx, 8:17].reshape(-1, 3, 3)
        fb = np.einsum("kji,kj->ki", rot, rec[idx, 20:23] - _G_W).tolist()
        quat_rows = list(rec[idx, 4:8])
        gb0, gb1, gb2 = nav.gyro_bias.tolist()
        ab0, ab1, ab2 = nav.accel_bias.tolist()
    out: list[Measurement] = []
    o = ki = 0
    for i in range(n):
        h, f_imu, f_fix, f_usbl, f_depth, f_baro = flags[i]
        r = rows[i]
        t_s = r[0]
        if f_imu:
            gb0 += cgw * z[o]
            gb1 += cgw * z[o + 1]
            gb2 += cgw * z[o + 2]
            ab0 += caw * z[o + 3]
            ab1 += caw * z[o + 4]
            ab2 += caw * z[o + 5]
            f = fb[ki]
            gyro = np.array([r[17] + gb0 + cgn * z[o + 6], r[18] + gb1 + cgn * z[o + 7],
                             r[19] + gb2 + cgn * z[o + 8]])
            accel = np.array([f[0] + ab0 + can * z[o + 9], f[1] + ab1 + can * z[o + 10],
                              f[2] + ab2 + can * z[o + 11]])
            out.append(ImuSample(t_s, gyro, accel))
            out.append(AttitudeSample(t_s, quat_rows[ki]))
            ki += 1
            o += 12
        if f_fix:
            p = np.array([r[1] + s0 * z[o], r[2] + s1 * z[o + 1], r[3] + s2 * z[o + 2]])
            out.append(PositionFix(t_s, p, np.asarray(pz.sigma_m), pz.source))
            o += 3
        if f_usbl:  # 2 Hz: exactly as the array form (and sample()) computes it
            pos = rec[i, 1:4]
            slant = float(np.linalg.norm(pos - np.asarray(uz.transceiver_m)))
            sig = np.full(3, uz.sigma_floor_m + uz.sigma_fraction_of_range * slant)
            out.append(UsblFix(t_s, pos + sig * za[o:o + 3], sig))
            o += 3
        if f_depth:
            out.append(DepthReading(t_s, np.float64(-h + dz.sigma_m * z[o]), dz.sigma_m))
            o += 1
        if f_baro:
            out.append(BaroReading(t_s, np.float64(h + bz.sigma_m * z[o]), bz.sigma_m))
            o += 1
    if imu_idx:
        nav.gyro_bias[:] = (gb0, gb1, gb2)
        nav.accel_bias[:] = (ab0, ab1, ab2)
    return out


def sample_batch_arrays(nav: NavSensors, rec: np.ndarray, first_tick: int) -> list[Measurement]:
    """The array form of sample_batch (its reference: tests/test_sim_fast.py checks the two give
    the same messages bit for bit). Fewer Python operations per tick, more numpy calls per
    batch: the faster of the two for long batches."""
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
