#!/usr/bin/env python3
"""Run Ekf21, Madgwick and Mahony on one BROAD trial, print the BROAD metrics and save a figure.

Usage (after the standard build, from the repository root):

    PYTHONPATH=build/python /usr/bin/python3 examples/broad_example.py [TRIAL.hdf5] [-o FIGURE.png]

TRIAL defaults to ../shared/data/broad/02_undisturbed_slow_rotation_B.hdf5 relative to the
repository. The BROAD dataset (Laidig et al., Data 6(7), 2021) is CC BY 4.0.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import orient
from orient import plot

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO.parent / "shared" / "data" / "broad" / "02_undisturbed_slow_rotation_B.hdf5"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trial", nargs="?", default=str(DEFAULT), help="BROAD trial (.hdf5)")
    ap.add_argument("-o", "--output", default="broad_example.png", help="figure file (PNG/PDF/SVG)")
    args = ap.parse_args(argv)

    path = Path(args.trial)
    if not path.is_file():
        print(f"BROAD trial not found: {path}\n"
              "Pass the path of a BROAD .hdf5 file (https://github.com/dlaidig/broad), "
              "e.g. ../shared/data/broad/02_undisturbed_slow_rotation_B.hdf5.", file=sys.stderr)
        return 4

    trial = orient.read_broad(str(path))
    rate = trial["sampling_rate"]
    n = trial["gyr"].shape[0]
    movement = trial["movement"]
    print(f"{path.name}: {n} samples at {rate:.3f} Hz ({n / rate:.1f} s), "
          f"{int(movement.sum())} in the movement phase")

    filters = {
        "Ekf21": orient.Ekf21(rate=rate),
        "Madgwick": orient.Madgwick(rate=rate, beta=0.1),
        "Mahony": orient.Mahony(rate=rate, kp=0.74, ki=0.0012),  # BROAD paper's tuning
    }
    errs = {}
    print(f"\n{'filter':10s} {'total':>8s} {'heading':>8s} {'inclin.':>8s}   RMSE [deg] over movement; time/sample")
    for name, f in filters.items():
        t0 = time.perf_counter()
        r = f.update_batch(trial["gyr"], trial["acc"], trial["mag"])
        dt = time.perf_counter() - t0
        e = orient.errors(r["quat"], trial["opt_quat"])
        s = orient.rmse(e, movement)
        errs[name] = e
        print(f"{name:10s} {s['total_deg']:8.2f} {s['heading_deg']:8.2f} {s['inclination_deg']:8.2f}"
              f"   {dt / n * 1e9:7.0f} ns")

    fig = plot.plot_error(trial["t"], errs, mask=movement, title=f"BROAD {path.stem}: orientation error")
    fig.savefig(args.output, dpi=110)
    print(f"\nfigure: {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
