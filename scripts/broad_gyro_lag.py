#!/usr/bin/env python3
"""How far a BROAD trial's gyroscope lags its optical reference (docs/accuracy.md, gyroscope latency).

For each trial: the body-frame rate of the optical reference, from consecutive quaternions
(ω at t_{k+1/2} = 2·vec(q_k* ⊗ q_{k+1}) / T, rows with NaN skipped), is compared with the gyroscope
shifted by s samples (linear interpolation), s from −3 to +3 in steps of 0.05; the s with the least
mean squared difference is the lag (positive: the gyroscope is late). Uses the filter not at all.

Usage: /usr/bin/python3 scripts/broad_gyro_lag.py [DIR]   (default ../shared/data/broad; needs h5py)
"""
import glob
import os
import sys

import h5py
import numpy as np


def quat_mul(a, b):
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], 1)


def lag_samples(q, gyr, period):
    conj = q.copy()
    conj[:, 1:] *= -1
    d = quat_mul(conj[:-1], q[1:])
    d[d[:, 0] < 0] *= -1
    w_ref = 2.0 * d[:, 1:] / period  # at (j + 1/2) T
    ok = np.isfinite(w_ref).all(axis=1)
    k = np.arange(len(gyr))
    best_s, best_e = 0.0, np.inf
    for s in np.arange(-3.0, 3.0001, 0.05):
        j = k - s - 0.5  # reference index at time (k - s) T
        j0 = np.floor(j).astype(int)
        frac = (j - j0)[:, None]
        valid = (j0 >= 0) & (j0 + 1 < len(w_ref))
        valid[valid] &= ok[j0[valid]] & ok[j0[valid] + 1]
        if not valid.any():
            continue
        w = (1 - frac[valid]) * w_ref[j0[valid]] + frac[valid] * w_ref[j0[valid] + 1]
        e = np.mean(np.sum((gyr[k[valid]] - w) ** 2, axis=1))
        if e < best_e:
            best_s, best_e = s, e
    return best_s


def main():
    folder = sys.argv[1] if len(sys.argv) > 1 else "../shared/data/broad"
    files = sorted(glob.glob(os.path.join(folder, "*.hdf5")))
    if not files:
        sys.exit(f"no .hdf5 files in {folder}")
    lags = []
    for f in files:
        with h5py.File(f, "r") as h:
            q, gyr, period = h["opt_quat"][()], h["imu_gyr"][()], 1.0 / float(h.attrs["sampling_rate"])
        s = lag_samples(q, gyr, period)
        lags.append(s * period)
        rate = np.sqrt(np.nanmean(np.sum(gyr ** 2, axis=1)))
        print(f"{os.path.basename(f)[:-5]:<50} lag {s * period * 1e3:+.2f} ms ({s:+.2f} samples), "
              f"rms |gyr| {rate:.2f} rad/s")
    print(f"median lag {np.median(lags) * 1e3:.2f} ms over {len(lags)} trials")


if __name__ == "__main__":
    main()
