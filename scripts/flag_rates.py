#!/usr/bin/python3
"""False-positive rates of Ekf21's rest detection and magnetic-disturbance detection (docs/accuracy.md).

The filter's per-sample `flags` column (`orient run`; bits in include/orient/ekf21.hpp) is compared
with what is known about the recording:

  rest (kFlagStill, the zero-rate update) should not fire while the sensor moves;
  magnetic disturbance (kFlagMagDisturbed | kFlagMagInflated) should not fire in an undisturbed room.

Recordings:
  * the undisturbed BROAD trials of --dataset (and of --stress-dataset, e.g. ../shared/data/broad-stress):
    rest is counted against (a) BROAD's movement mask (every sample of the movement phase counts as
    moving, breaks included) and (b) the optical reference: moving = movement phase and a reference
    angular rate above --ref-rate deg/s or a speed above --ref-speed m/s (both from opt_quat / opt_pos
    differenced over --ref-window s), which leaves the breaks out. Magnetic flags are counted over all
    samples after the initialisation (the room is undisturbed throughout).
  * the simulator's stress recordings (`orient simulate --scenario NAME --truth ...`): moving = the
    truth's `still` column is 0; the simulated field is undisturbed in all of them.

Samples flagged kFlagInitialising are left out of every count. Standard library plus numpy and h5py.

Usage (from the repo root, after building the CLI):
    scripts/flag_rates.py [--orient build/bin/orient] [--dataset ../shared/data/broad]
        [--stress-dataset ../shared/data/broad-stress] [--scenarios bursts,spin,...] [--set k=v ...]
        [--json rates.json] [--markdown rates.md]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

FLAG_INITIALISING = 1 << 0
FLAG_STILL = 1 << 1
FLAG_MAG_DISTURBED = 1 << 2
FLAG_MAG_INFLATED = 1 << 10
SCENARIOS = ("bursts", "spin", "vibration", "slowturn", "hardiron", "brisk", "slow", "shaking")


def read_columns(path, names):
    """Columns `names` of a CSV with a header line, as float arrays."""
    with open(path) as f:
        header = f.readline().strip().split(",")
    missing = [n for n in names if n not in header]
    if missing:
        raise RuntimeError(f"{path}: no column(s) {missing} in the header {header}")
    idx = [header.index(n) for n in names]
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=idx, ndmin=2)
    return [data[:, k] for k in range(len(names))]


def run_flags(orient, inp, sets, tmp, extra=()):
    out = os.path.join(tmp, "run.csv")
    cmd = [orient, "run", inp, "-q", "-o", out] + list(extra)
    for s in sets:
        cmd += ["--set", s]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {r.returncode}: {r.stderr.strip()}")
    (flags,) = read_columns(out, ["flags"])
    return flags.astype(np.int64)


def rates(flags, moving, valid=None):
    """Counts and rates; `moving` marks samples on which a rest flag is a false positive."""
    ok = (flags & FLAG_INITIALISING) == 0
    if valid is not None:
        ok &= valid
    still = (flags & FLAG_STILL) != 0
    magd = (flags & FLAG_MAG_DISTURBED) != 0
    magi = (flags & FLAG_MAG_INFLATED) != 0
    mv = moving & ok
    rest = ok & ~moving
    return {
        "samples": int(ok.sum()),
        "moving": int(mv.sum()),
        "rest_fp": float((still & mv).sum() / max(1, mv.sum())),
        "rest_detected": float((still & rest).sum() / max(1, rest.sum())) if rest.any() else None,
        "mag_disturbed": float((magd & ok).sum() / max(1, ok.sum())),
        "mag_inflated": float((magi & ok).sum() / max(1, ok.sum())),
        "mag_any": float(((magd | magi) & ok).sum() / max(1, ok.sum())),
    }


def reference_motion(h5, window_s, rate_thr_dps, speed_thr):
    """Moving according to the optical reference (angular rate or speed above a threshold)."""
    fs = float(h5.attrs["sampling_rate"])
    q = np.asarray(h5["opt_quat"], dtype=float)
    p = np.asarray(h5["opt_pos"], dtype=float)
    n = len(q)
    k = max(1, int(round(window_s * fs / 2)))
    i0 = np.clip(np.arange(n) - k, 0, n - 1)
    i1 = np.clip(np.arange(n) + k, 0, n - 1)
    span = (i1 - i0) / fs
    span[span == 0] = np.nan
    # angle of q(i0)* q(i1)
    dot = np.abs(np.sum(q[i0] * q[i1], axis=1))
    ang = 2 * np.arccos(np.clip(dot, 0, 1))
    rate = np.degrees(ang) / span
    speed = np.linalg.norm(p[i1] - p[i0], axis=1) / span
    valid = np.isfinite(rate) & np.isfinite(speed)
    moving = (np.nan_to_num(rate) > rate_thr_dps) | (np.nan_to_num(speed) > speed_thr)
    return moving, valid


def broad_rows(a, dataset, tmp, h5py):
    with open(os.path.join(dataset, "trials.json")) as f:
        meta = json.load(f)
    rows = []
    for fn in sorted(os.listdir(dataset)):
        if not fn.endswith(".hdf5"):
            continue
        name = fn[:-5]
        if "undisturbed" not in meta["trials"].get(name, {}).get("groups", []):
            continue
        path = os.path.join(dataset, fn)
        flags = run_flags(a.orient, path, a.set, tmp)
        with h5py.File(path, "r") as h5:
            movement = np.asarray(h5["movement"], dtype=bool)
            ref_moving, ref_valid = reference_motion(h5, a.ref_window, a.ref_rate, a.ref_speed)
        if len(movement) != len(flags):
            raise RuntimeError(f"{path}: {len(flags)} output rows for {len(movement)} samples")
        r_mask = rates(flags, movement)
        r_ref = rates(flags, movement & ref_moving, ref_valid)
        rows.append({"recording": name, "kind": "BROAD", "rest_fp_movement": r_mask["rest_fp"],
                     "rest_fp_reference": r_ref["rest_fp"], "moving_ref": r_ref["moving"],
                     "rest_detected": r_ref["rest_detected"], **{
                         k: r_mask[k] for k in ("samples", "moving", "mag_disturbed", "mag_inflated", "mag_any")}})
        print(f"  {name}: done", file=sys.stderr, flush=True)
    return rows


def sim_rows(a, tmp):
    rows = []
    for sc in a.scenarios:
        imu, truth = os.path.join(tmp, f"{sc}.csv"), os.path.join(tmp, f"{sc}_truth.csv")
        cmd = [a.orient, "simulate", "--scenario", sc, "--rate", f"{a.rate:g}", "-o", imu, "--truth", truth]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)}: exit {r.returncode}: {r.stderr.strip()}")
        flags = run_flags(a.orient, imu, a.set, tmp)
        (still,) = read_columns(truth, ["still"])
        moving = still < 0.5
        rr = rates(flags, moving)
        rows.append({"recording": f"sim {sc} ({a.rate:g} Hz)", "kind": "simulated", "rest_fp_movement": rr["rest_fp"],
                     "rest_fp_reference": rr["rest_fp"], "moving_ref": rr["moving"], "rest_detected": rr["rest_detected"],
                     **{k: rr[k] for k in ("samples", "moving", "mag_disturbed", "mag_inflated", "mag_any")}})
        print(f"  sim {sc}: done", file=sys.stderr, flush=True)
    return rows


def pct(x):
    return "–" if x is None else f"{100 * x:.1f} %"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--orient", default="build/bin/orient")
    ap.add_argument("--dataset", default="../shared/data/broad")
    ap.add_argument("--stress-dataset", default="../shared/data/broad-stress",
                    help="another BROAD-layout folder (skipped when absent; '' = none)")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS), help="simulator scenarios ('' = none)")
    ap.add_argument("--rate", type=float, default=100.0, help="sampling rate of the simulated recordings, Hz")
    ap.add_argument("--set", action="append", default=[], metavar="K=V", help="filter parameter (repeatable)")
    ap.add_argument("--ref-window", type=float, default=0.2, help="s, differencing window of the reference")
    ap.add_argument("--ref-rate", type=float, default=3.0, help="deg/s, reference rate counted as moving")
    ap.add_argument("--ref-speed", type=float, default=0.03, help="m/s, reference speed counted as moving")
    ap.add_argument("--json", help="write the rows as JSON here ('-' = stdout)")
    ap.add_argument("--markdown", help="write the markdown table here (default: stdout)")
    a = ap.parse_args()
    a.scenarios = [s for s in a.scenarios.split(",") if s]
    if not (os.path.isfile(a.orient) and os.access(a.orient, os.X_OK)):
        sys.exit(f"flag_rates: {a.orient}: not an executable (build the CLI or pass --orient)")

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folders = [d for d in (a.dataset, a.stress_dataset) if d]
        if folders:
            import h5py  # only needed for BROAD
            for d in folders:
                if os.path.isfile(os.path.join(d, "trials.json")):
                    rows += broad_rows(a, d, tmp, h5py)
                else:
                    print(f"flag_rates: {d}: no trials.json, skipped", file=sys.stderr)
        rows += sim_rows(a, tmp)

    md = ["| recording | samples | rest flagged in movement phase | rest flagged while moving (reference) "
          "| rest flagged while not moving | mag disturbed (skipped) | mag inflated | mag flagged (either) |",
          "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        md.append(f"| {r['recording']} | {r['samples']} | {pct(r['rest_fp_movement'])} | "
                  f"{pct(r['rest_fp_reference'])} | {pct(r['rest_detected'])} | {pct(r['mag_disturbed'])} | {pct(r['mag_inflated'])} | "
                  f"{pct(r['mag_any'])} |")
    for kind in ("BROAD", "simulated"):
        sel = [r for r in rows if r["kind"] == kind]
        if sel:
            def m(k):
                return sum(r[k] for r in sel) / len(sel)
            md.append(f"| **mean, {kind}** ({len(sel)}) | | **{pct(m('rest_fp_movement'))}** | "
                      f"**{pct(m('rest_fp_reference'))}** | | **{pct(m('mag_disturbed'))}** | "
                      f"**{pct(m('mag_inflated'))}** | **{pct(m('mag_any'))}** |")
    text = "\n".join(md) + "\n"
    if a.markdown:
        with open(a.markdown, "w") as f:
            f.write(text)
    else:
        print(text)
    if a.json:
        out = {"set": a.set, "ref_window_s": a.ref_window, "ref_rate_dps": a.ref_rate, "ref_speed_ms": a.ref_speed,
               "rows": rows}
        if a.json == "-":
            json.dump(out, sys.stdout, indent=1)
            print()
        else:
            with open(a.json, "w") as f:
                json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
