#!/usr/bin/python3
"""Plot error-over-time series written by `orient eval --dataset DIR --series OUTDIR`.

Usage: scripts/plot_errors.py OUT.png SERIES.csv [SERIES.csv ...]
Each CSV has the header t,total_deg,heading_deg,inclination_deg,movement; one subplot per file,
the movement phase (the samples scored) shaded. Needs numpy and matplotlib (Debian python3-matplotlib).
"""
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main():
    if len(sys.argv) < 3:
        print(__doc__)
        return 2
    out, files = sys.argv[1], sys.argv[2:]
    fig, axes = plt.subplots(len(files), 1, figsize=(10, 3.2 * len(files)), squeeze=False)
    for ax, f in zip(axes[:, 0], files):
        d = np.genfromtxt(f, delimiter=",", names=True)
        t = d["t"]
        ax.fill_between(t, 0, 1, where=d["movement"] > 0.5, color="0.92", transform=ax.get_xaxis_transform(),
                        label="movement (scored)")
        ax.plot(t, d["total_deg"], lw=0.8, label="total")
        ax.plot(t, d["heading_deg"], lw=0.8, label="heading")
        ax.plot(t, d["inclination_deg"], lw=0.8, label="inclination")
        ax.set_title(os.path.basename(f).replace("_errors.csv", ""))
        ax.set_ylabel("error [deg]")
        ax.set_ylim(bottom=0)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main())
