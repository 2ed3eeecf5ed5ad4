#!/usr/bin/env bash
# End-to-end rate of `orient run` against the filter alone, side by side, on one large recording:
# a simulated 1-hour, 100 Hz 9D recording (360,000 samples) as CSV and as a BROAD-layout HDF5 file
# (written with h5py from the same CSV). Per round, interleaved: the filter alone on the samples in
# memory (orient-filter-rate: update + every value of an output row, no parsing or writing), then
# `orient run` CSV→CSV and HDF5→HDF5 (whole process: reading, filtering, formatting, writing). Each
# figure is the best of RUNS rounds; the ratios are run rate / filter-only rate.
# Usage: bench/run_io.sh [BUILD_DIR] [RUNS]
set -euo pipefail
build=${1:-build}
runs=${2:-3}
orient="$build/bin/orient"
rate="$build/bin/orient-filter-rate"
[ -x "$rate" ] || rate="$build/bench/orient-filter-rate"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$orient" simulate --scenario brisk --duration 3600 --seed 1 -o "$tmp/in.csv" 2> /dev/null
/usr/bin/python3 - "$tmp/in.csv" "$tmp/in.h5" << 'PY'
import sys, numpy as np, h5py
d = np.loadtxt(sys.argv[1], delimiter=",", skiprows=1)
with h5py.File(sys.argv[2], "w") as f:
    f["imu_gyr"], f["imu_acc"], f["imu_mag"] = d[:, 1:4], d[:, 4:7], d[:, 7:10]
    f["opt_quat"] = np.full((len(d), 4), np.nan)
    f["movement"] = np.zeros(len(d), dtype=np.uint8)
    f.attrs["sampling_rate"] = 1.0 / np.median(np.diff(d[:, 0]))
PY
samples=$(($(wc -l < "$tmp/in.csv") - 1))
echo "input: $samples samples; CSV $(stat -c %s "$tmp/in.csv") bytes, HDF5 $(stat -c %s "$tmp/in.h5") bytes; $(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg)"
secs() { # wall seconds of "$@"
  local s e
  s=$(date +%s.%N)
  "$@" > /dev/null 2>&1
  e=$(date +%s.%N)
  awk -v s="$s" -v e="$e" 'BEGIN { printf "%.4f", e - s }'
}
best_filter=1e9 best_csv=1e9 best_h5=1e9
for r in $(seq "$runs"); do
  f=$("$rate" "$tmp/in.csv" 1 | sed -E 's/.*: ([0-9.]+) s,.*/\1/')
  c=$(secs "$orient" run "$tmp/in.csv" -o "$tmp/out.csv")
  h=$(secs "$orient" run "$tmp/in.h5" -o "$tmp/out.h5")
  echo "round $r: filter only $f s, run CSV->CSV $c s, run HDF5->HDF5 $h s"
  best_filter=$(awk -v a="$best_filter" -v b="$f" 'BEGIN { print (b < a ? b : a) }')
  best_csv=$(awk -v a="$best_csv" -v b="$c" 'BEGIN { print (b < a ? b : a) }')
  best_h5=$(awk -v a="$best_h5" -v b="$h" 'BEGIN { print (b < a ? b : a) }')
done
awk -v n="$samples" -v f="$best_filter" -v c="$best_csv" -v h="$best_h5" 'BEGIN {
  printf "best of rounds      seconds   samples/s   of filter-only\n"
  printf "filter only        %8.3f  %10.0f   100 %%\n", f, n / f
  printf "run CSV->CSV       %8.3f  %10.0f   %.0f %%\n", c, n / c, 100 * f / c
  printf "run HDF5->HDF5     %8.3f  %10.0f   %.0f %%\n", h, n / h, 100 * f / h
}'
