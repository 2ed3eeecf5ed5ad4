#!/usr/bin/env bash
# Builds the libFuzzer targets with clang and runs each for SECONDS (default 600), starting from
# seed corpora made here. Crashes land in fuzz/artifacts/; each one found must become a
# regression test (tests/test_fuzz_regressions.cpp) with the input that found it.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_EACH=${1:-600}
# FUZZ_TARGETS="hdf5 ekf21" runs only those targets (default: all four)
CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DORIENT_FUZZ=ON \
  -DORIENT_BUILD_TESTS=OFF -DORIENT_BUILD_BENCH=OFF -DORIENT_BUILD_PYTHON=OFF -DORIENT_BUILD_APPS=OFF >/dev/null
cmake --build build-fuzz -j2 >/dev/null
work=build-fuzz/corpus
mkdir -p "$work"/{csv,hdf5,ekf21,params_json} fuzz/artifacts
# seeds: CSV fixtures of the tests, with a leading option byte
for f in tests/data/io/*.csv tests/data/cli/*.csv; do
  [ -f "$f" ] || continue
  { printf '\0'; head -c 4000 "$f"; } > "$work/csv/$(basename "$f")"
done
printf '\0t,gx,gy,gz,ax,ay,az,mx,my,mz\n0,0,0,0,0,0,9.8,20,0,-40\n' > "$work/csv/minimal"
# a small BROAD-layout HDF5 file, made with h5py
/usr/bin/python3 - "$work/hdf5/seed.hdf5" <<'PY'
import sys, numpy as np, h5py
with h5py.File(sys.argv[1], "w") as f:
    n = 16
    f["imu_gyr"] = np.zeros((n, 3)); f["imu_acc"] = np.tile([0, 0, 9.81], (n, 1))
    f["imu_mag"] = np.tile([0, 20, -40], (n, 1)); f["opt_quat"] = np.tile([1.0, 0, 0, 0], (n, 1))
    f["movement"] = np.ones(n, dtype=bool); f.attrs["sampling_rate"] = 100.0
PY
/usr/bin/python3 -c "
import struct,sys
vals=[0.0,0.0,0.0, 0.0,0.0,9.81, 20.0,0.0,-40.0, 0.01]*8
open('$work/ekf21/still','wb').write(struct.pack('<%dd'%len(vals),*vals))"
echo '{"gyr_noise": 0.005, "frame": "enu", "dip_deg": null}' > "$work/params_json/seed.json"
for t in ${FUZZ_TARGETS:-csv hdf5 ekf21 params_json}; do
  bin=build-fuzz/bin/fuzz_$t
  [ -x "$bin" ] || continue
  echo "== fuzz_$t for $SECONDS_EACH s"
  extra=""
  # libhdf5 itself leaks a few bytes on some corrupt files (the stack is entirely inside
  # libhdf5_serial, our handles are RAII-closed): leak detection off for that target only.
  [ "$t" = hdf5 ] && extra="-detect_leaks=0"
  # libhdf5 asks malloc for absurd sizes (2^63 bytes) on some corrupt files and handles the NULL
  # it gets from a real malloc (readBroad then reports the file as corrupt): let ASan's malloc
  # return NULL too instead of aborting. On others it callocs ~2 GB and fails before touching it:
  # glibc hands out lazily zeroed pages (0.03 s, 13 MB in a Release build), ASan's calloc zeroes
  # them all (7.7 s, 2.2 GB: a libFuzzer out-of-memory); max_allocation_size_mb makes that a NULL.
  export ASAN_OPTIONS=allocator_may_return_null=1:max_allocation_size_mb=1024
  if [ "$t" = hdf5 ]; then
    # libhdf5 1.10 itself crashes on some corrupt files (fuzz/README.md); readBroad() survives them
    # by reading in a child process, but this target reads in-process so that libFuzzer sees the
    # coverage. Restart after each crash until the time is used up, keeping the corpus; every
    # crash input is then checked against `orient`'s child-process reader (it must end in an
    # error message and exit status 3, never a crash).
    start=$(date +%s)
    restarts=0
    while :; do
      left=$((SECONDS_EACH - ($(date +%s) - start)))
      [ "$left" -gt 5 ] && [ "$restarts" -lt 200 ] || break
      "$bin" $extra -max_total_time="$left" -timeout=10 -rss_limit_mb=2048 -artifact_prefix=fuzz/artifacts/ \
        -print_final_stats=1 "$work/$t" > "build-fuzz/fuzz_$t.$restarts.log" 2>&1 || true
      grep -E "^stat::number_of_executed_units|SUMMARY|Test unit written" "build-fuzz/fuzz_$t.$restarts.log" || true
      restarts=$((restarts + 1))
    done
    echo "runs: $restarts (a restart follows each crash)"
  else
    "$bin" $extra -max_total_time="$SECONDS_EACH" -timeout=10 -rss_limit_mb=2048 -artifact_prefix=fuzz/artifacts/ \
      -print_final_stats=1 "$work/$t" 2>&1 | grep -E "^stat::|Done|ERROR|SUMMARY|crash-|timeout-" || true
  fi
  echo "corpus files: $(ls "$work/$t" | wc -l)"
done
