#!/usr/bin/env bash
# End-to-end rate of `orient run` against the filter alone, side by side, on one large recording:
# a simulated 1-hour, 100 Hz 9D recording (360,000 samples) as CSV and as a BROAD-layout HDF5 file
# (written with h5py from the same CSV). Per round, interleaved: the filter alone on the samples in
# memory (orient-filter-rate: update + every value of an output row, no parsing or writing), then
# `orient run` CSV→CSV and HDF5→HDF5 (whole process: reading, filtering, formatting, writing). Each
# figure is the best of RUNS rounds, wall clock and CPU seconds (user + system: the figure to compare
# when the machine is loaded); the ratios are run rate / filter-only rate; peak RSS is the largest of
# the rounds (/usr/bin/time %M: the largest process, the HDF5 reader process included).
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
# wall and CPU (user + system) seconds and peak RSS (MiB) of "$@", whole process
timed() {
  /usr/bin/time -f "%e %U %S %M" -o "$tmp/time" "$@" > /dev/null 2>&1
  awk '{ printf "%.4f %.4f %.1f\n", $1, $2 + $3, $4 / 1024 }' "$tmp/time"
}
min() { awk -v a="$1" -v b="$2" 'BEGIN { print (b < a ? b : a) }'; }
max() { awk -v a="$1" -v b="$2" 'BEGIN { print (b > a ? b : a) }'; }
fw=1e9 fc=1e9 cw=1e9 cc=1e9 hw=1e9 hc=1e9 cm=0 hm=0
for r in $(seq "$runs"); do
  read -r f_wall f_cpu < <("$rate" "$tmp/in.csv" 1 | sed -E 's/.*wall ([0-9.]+) s.*cpu ([0-9.]+) s.*/\1 \2/')
  read -r c_wall c_cpu c_mib < <(timed "$orient" run "$tmp/in.csv" -o "$tmp/out.csv")
  read -r h_wall h_cpu h_mib < <(timed "$orient" run "$tmp/in.h5" -o "$tmp/out.h5")
  echo "round $r (wall/cpu s): filter only $f_wall/$f_cpu, run CSV->CSV $c_wall/$c_cpu, run HDF5->HDF5 $h_wall/$h_cpu"
  cm=$(max "$cm" "$c_mib") hm=$(max "$hm" "$h_mib")
  fw=$(min "$fw" "$f_wall") fc=$(min "$fc" "$f_cpu")
  cw=$(min "$cw" "$c_wall") cc=$(min "$cc" "$c_cpu")
  hw=$(min "$hw" "$h_wall") hc=$(min "$hc" "$h_cpu")
done
awk -v n="$samples" -v fw="$fw" -v fc="$fc" -v cw="$cw" -v cc="$cc" -v hw="$hw" -v hc="$hc" -v cm="$cm" -v hm="$hm" 'BEGIN {
  printf "best of rounds   wall s  samples/s  of filter   cpu s  samples/cpu-s  of filter  peak MiB\n"
  printf "filter only     %7.3f %10.0f    100 %%  %7.3f %10.0f       100 %%\n", fw, n / fw, fc, n / fc
  printf "run CSV->CSV    %7.3f %10.0f  %5.0f %%  %7.3f %10.0f     %5.0f %%  %8.1f\n", cw, n / cw, 100 * fw / cw, cc, n / cc, 100 * fc / cc, cm
  printf "run HDF5->HDF5  %7.3f %10.0f  %5.0f %%  %7.3f %10.0f     %5.0f %%  %8.1f\n", hw, n / hw, 100 * fw / hw, hc, n / hc, 100 * fc / hc, hm
  printf "(run: whole process with start-up and reading; a loaded machine inflates wall times, compare cpu)\n"
}'
