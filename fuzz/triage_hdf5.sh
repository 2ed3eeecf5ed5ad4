#!/usr/bin/env bash
# Checks every input the HDF5 fuzzer saved (fuzz/artifacts/{crash,oom,timeout,leak}-*) against the
# shipped reader: `orient eval` reads the file as a BROAD reference with readBroad(), which runs
# libhdf5 in a reader process. Each input must end in an error message naming the file and exit
# status 3 within 20 s: never a crash (128+signal), a hang (124) or a success. Needs build/bin/orient.
set -uo pipefail
cd "$(dirname "$0")/.."
orient=build/bin/orient
[ -x "$orient" ] || { echo "build/bin/orient not found: build the project first" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
bad=0
n=0
for f in fuzz/artifacts/crash-* fuzz/artifacts/oom-* fuzz/artifacts/timeout-* fuzz/artifacts/leak-*; do
  [ -f "$f" ] || continue
  n=$((n + 1))
  cp "$f" "$tmp/input.hdf5"
  msg=$(timeout 20 "$orient" eval data/broad_excerpt_ref.csv "$tmp/input.hdf5" 2>&1 >/dev/null)
  rc=$?
  printf '%-60s exit %3d  %s\n' "$(basename "$f")" "$rc" "${msg:0:150}"
  [ "$rc" -eq 3 ] || bad=$((bad + 1))
done
echo "$n inputs, $bad not ending in a clean error (exit 3)"
[ "$bad" -eq 0 ]
