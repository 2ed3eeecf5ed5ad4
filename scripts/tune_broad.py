#!/usr/bin/env python3
"""Reproducible search for the Ekf21 defaults on a BROAD-layout folder (docs/accuracy.md).

Coordinate descent over a few physically meaningful parameters (noise densities and time constants):
for each parameter in turn, try the current value times each factor in FACTORS, keep the best, and
sweep again until a sweep changes nothing (or --sweeps is reached). Every candidate is scored with

    orient eval --dataset DIR --set name=value ... --json OUT

and the objective is the mean total RMSE over all trials plus the mean inclination RMSE (both in
degrees, "all_trials" group), so that a heading gain is not bought with tilt. Deterministic: the
filter is deterministic and the search order fixed. Standard library only.

Usage (from the repo root, after building the CLI):
    scripts/tune_broad.py [--orient build/bin/orient] [--dataset ../shared/data/broad]
                          [--log tune_log.csv] [--sweeps 3]
The defaults were chosen with this script on the 14 shipped trials ONLY; see docs/accuracy.md.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile

# name: (start value, lower bound, upper bound) -- units in include/orient/ekf21.hpp
PARAMS = {
    "gyr_noise": (0.01, 1e-4, 1.0),          # rad/s/sqrt(Hz)
    "acc_noise": (0.5, 1e-3, 10.0),          # m/s^2/sqrt(Hz)
    "mag_noise": (3.0, 1e-2, 100.0),         # uT/sqrt(Hz)
    "acc_lowpass_tau": (1.5, 0.0, 20.0),     # s
    "mag_bias_sigma0": (2.0, 0.0, 50.0),     # uT
    "mag_recovery_time": (0.3, 0.0, 10.0),   # s
}
FACTORS = (0.5, 0.7, 1.4, 2.0)


def evaluate(orient, dataset, values, cache):
    key = tuple(sorted(values.items()))
    if key in cache:
        return cache[key]
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "eval.json")
        cmd = [orient, "eval", "--dataset", dataset, "--quiet", "--json", out]
        for k, v in values.items():
            cmd += ["--set", f"{k}={v:.6g}"]
        subprocess.run(cmd, check=True)
        with open(out) as f:
            res = json.load(f)
    g = res["groups"]["all_trials"]
    score = g["total_deg"] + g["inclination_deg"]
    cache[key] = (score, g)
    return cache[key]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--orient", default="build/bin/orient")
    ap.add_argument("--dataset", default="../shared/data/broad")
    ap.add_argument("--log", default="tune_log.csv")
    ap.add_argument("--sweeps", type=int, default=3)
    a = ap.parse_args()
    cur = {k: v[0] for k, v in PARAMS.items()}
    cache = {}
    log = open(a.log, "w", newline="")
    w = csv.writer(log)
    w.writerow(list(PARAMS) + ["total_deg", "heading_deg", "inclination_deg", "objective"])

    def score(vals):
        s, g = evaluate(a.orient, a.dataset, vals, cache)
        w.writerow([f"{vals[k]:.6g}" for k in PARAMS] +
                   [f"{g['total_deg']:.4f}", f"{g['heading_deg']:.4f}", f"{g['inclination_deg']:.4f}", f"{s:.4f}"])
        log.flush()
        return s, g

    best, g = score(cur)
    print(f"start: objective {best:.3f} (total {g['total_deg']:.3f}, incl {g['inclination_deg']:.3f})")
    for sweep in range(a.sweeps):
        changed = False
        for name, (_, lo, hi) in PARAMS.items():
            for f in FACTORS:
                cand = dict(cur)
                cand[name] = min(hi, max(lo, cur[name] * f))
                if cand[name] == cur[name]:
                    continue
                s, g = score(cand)
                if s < best - 1e-4:
                    best, cur, changed = s, cand, True
                    print(f"sweep {sweep + 1}: {name} = {cand[name]:.4g} -> objective {s:.3f} "
                          f"(total {g['total_deg']:.3f}, incl {g['inclination_deg']:.3f})")
        if not changed:
            break
    print("best:", " ".join(f"--set {k}={v:.4g}" for k, v in cur.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
