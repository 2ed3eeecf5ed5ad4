#!/usr/bin/env python3
"""The ablation table of docs/accuracy.md: one change from the Ekf21 defaults per row, scored on a
BROAD-layout folder with `orient eval --dataset DIR --set ... --json`.

Columns (degrees): mean total / heading / inclination RMSE over all trials present, "und" = mean
total over the undisturbed trials, "mag" = mean total over the magnetic-disturbance trials 29, 31,
32, 35, and mag − und (the accuracy target is ≤ 1.5°). Prints a Markdown table. Standard library only.

Usage (from the repo root, after building the CLI):
    scripts/ablations_broad.py [--orient build/bin/orient] [--dataset ../shared/data/broad]
"""
import argparse
import json
import os
import subprocess
import tempfile

VARIANTS = [
    ("**defaults**", []),
    ("no latency prediction (`gyr_latency=0`, the paper)", ["gyr_latency=0"]),
    ("`gyr_latency=0.002` (the BROAD optimum, see below)", ["gyr_latency=0.002"]),
    ("one-step (`covariance_inflation=false`)", ["covariance_inflation=false"]),
    ("two-step with a low gate (`inflation_gate=3`)", ["inflation_gate=3"]),
    ("without gyro-bias state (x_g frozen: `gyr_bias_rw=0`, `gyr_bias_sigma0=0`)",
     ["gyr_bias_rw=0", "gyr_bias_sigma0=0"]),
    ("without acc-bias state (x_a frozen at 0)", ["acc_bias_rw=0", "acc_bias_sigma0=0"]),
    ("acc-bias state as before (σ0 0.05 m/s², rw 1e-5)", ["acc_bias_sigma0=0.05", "acc_bias_rw=1e-5"]),
    ("without mag-bias state (x_m frozen at 0)", ["mag_bias_rw=0", "mag_bias_sigma0=0"]),
    ("6D (no magnetometer)", ["--no-mag"]),
    ("9D with full 3D mag update (`mag_heading_only=false`)", ["mag_heading_only=false"]),
    ("no rest detection", ["rest_detection=false"]),
    ("no magnetic disturbance rejection", ["mag_rejection=false"]),
    ("no magnetic disturbance rejection and no heading re-acquisition",
     ["mag_rejection=false", "heading_reset_deg=0"]),
    ("no earth-frame acc low-pass (`acc_lowpass_tau=0`)", ["acc_lowpass_tau=0"]),
    ("`mag_accept_time=30` (old)", ["mag_accept_time=30"]),
    ("`mag_recovery_time=1` (old)", ["mag_recovery_time=1"]),
    ("tilt re-acquisition off (`tilt_reset_deg=0`)", ["tilt_reset_deg=0"]),
]
MAG_TRIALS = ("29_", "31_", "32_", "35_")


def score(orient, dataset, changes):
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "eval.json")
        cmd = [orient, "eval", "--dataset", dataset, "--quiet", "--json", out]
        for c in changes:
            cmd += [c] if c.startswith("--") else ["--set", c]
        subprocess.run(cmd, check=True)
        with open(out) as f:
            return json.load(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--orient", default="build/bin/orient")
    ap.add_argument("--dataset", default="../shared/data/broad")
    a = ap.parse_args()
    print("| variant | total | heading | incl. | und | mag | mag − und |")
    print("|---|---|---|---|---|---|---|")
    for name, changes in VARIANTS:
        r = score(a.orient, a.dataset, changes)
        g = r["groups"]["all_trials"]
        und = r["groups"]["undisturbed"]["total_deg"]
        mags = [t["total_deg"] for n, t in r["trials"].items() if n.startswith(MAG_TRIALS)]
        mag = sum(mags) / len(mags) if mags else float("nan")
        print(f"| {name} | {g['total_deg']:.2f} | {g['heading_deg']:.2f} | {g['inclination_deg']:.2f} | "
              f"{und:.2f} | {mag:.2f} | {mag - und:.2f} |")


if __name__ == "__main__":
    main()
