#!/usr/bin/python3
"""Regenerate data/broad_excerpt.csv and data/broad_excerpt_ref.csv from the BROAD trial
02_undisturbed_slow_rotation_B.hdf5 (Laidig et al., Data 6(7) 2021, doi:10.3390/data6070072, CC BY 4.0).

Usage: /usr/bin/python3 data/make_broad_excerpt.py [BROAD_DIR] [SECONDS]
(defaults: ../shared/data/broad relative to the repository, 60 s). Needs numpy and h5py.
"""
import os
import sys

import h5py
import numpy as np

here = os.path.dirname(os.path.abspath(__file__))
broad_dir = sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "..", "shared", "data", "broad")
seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 60.0
src = os.path.join(broad_dir, "02_undisturbed_slow_rotation_B.hdf5")

with h5py.File(src, "r") as f:
    rate = float(f.attrs["sampling_rate"])
    n = min(int(round(seconds * rate)), f["imu_gyr"].shape[0])
    gyr = np.asarray(f["imu_gyr"][:n])
    acc = np.asarray(f["imu_acc"][:n])
    mag = np.asarray(f["imu_mag"][:n])
    quat = np.asarray(f["opt_quat"][:n])
    movement = np.asarray(f["movement"][:n]).astype(int)

t = np.arange(n) / rate


def g(x, digits):
    return "nan" if not np.isfinite(x) else f"{x:.{digits}g}"


with open(os.path.join(here, "broad_excerpt.csv"), "w") as out:
    out.write("t,gx,gy,gz,ax,ay,az,mx,my,mz\n")
    for i in range(n):
        vals = [f"{t[i]:.6f}"] + [g(v, 7) for v in (*gyr[i], *acc[i], *mag[i])]
        out.write(",".join(vals) + "\n")

with open(os.path.join(here, "broad_excerpt_ref.csv"), "w") as out:
    out.write("t,qw,qx,qy,qz,movement\n")
    for i in range(n):
        vals = [f"{t[i]:.6f}"] + [g(v, 8) for v in quat[i]] + [str(movement[i])]
        out.write(",".join(vals) + "\n")

print(f"{n} samples ({n / rate:.1f} s at {rate:.4f} Hz), movement from sample {int(np.argmax(movement))}")
