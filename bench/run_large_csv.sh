#!/usr/bin/env bash
# End-to-end throughput of `orient run` on a large CSV (issue 9): simulates a 1-hour, 100 Hz 9D
# recording (360,000 samples) once, then times `orient run` on it (whole process: parsing, filter,
# writing the estimate CSV) and prints samples/s and input MB/s. Usage: bench/run_large_csv.sh [BUILD_DIR] [RUNS]
set -euo pipefail
build=${1:-build}
runs=${2:-3}
orient="$build/bin/orient"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$orient" simulate --scenario brisk --duration 3600 --seed 1 -o "$tmp/in.csv" 2> /dev/null
bytes=$(stat -c %s "$tmp/in.csv")
samples=$(($(wc -l < "$tmp/in.csv") - 1))
echo "input: $samples samples, $bytes bytes"
for _ in $(seq "$runs"); do
  start=$(date +%s.%N)
  "$orient" run "$tmp/in.csv" -o "$tmp/out.csv" > /dev/null 2>&1
  end=$(date +%s.%N)
  awk -v s="$start" -v e="$end" -v n="$samples" -v b="$bytes" \
    'BEGIN { t = e - s; printf "%.3f s  %.0f samples/s  %.1f MB/s\n", t, n / t, b / t / 1e6 }'
done
