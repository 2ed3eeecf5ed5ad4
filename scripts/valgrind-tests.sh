#!/usr/bin/env bash
# Runs every GoogleTest program of a build under valgrind memcheck. Not part of CI (about 20x slower than a native run).
# Usage: scripts/valgrind-tests.sh [BUILD_DIR=build]   -> one log per program in BUILD_DIR/valgrind/
# Exit status 1 if any program reports a memcheck error or a definite leak, or fails a test.
# Programs that spawn the CLI (test_cli & co.) check the parent only (no --trace-children).
# readBroad() forks a reader process, which valgrind follows: on the corrupt fuzz inputs the reader
# reports libhdf5's own invalid reads/writes before it dies — that is what the reader is for. The
# verdict is the test program's exit status (errors in the test process itself give 99).
set -uo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
out="$build/valgrind"
mkdir -p "$out"
status=0
for t in "$build"/bin/test_*; do
  name=$(basename "$t")
  [ "$name" = test_long ] && continue  # the long run (label long) is not part of the suite
  log="$out/$name.log"
  start=$(date +%s)
  # nouserintercepts: test_no_alloc replaces operator new/delete (counting, on malloc/free); valgrind
  # must leave that replacement alone, or it pairs its own new with the test's delete (false mismatch).
  valgrind --tool=memcheck --soname-synonyms=somalloc=nouserintercepts --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite \
    --suppressions=.ci/valgrind.supp "$t" --gtest_brief=1 >"$log" 2>&1
  rc=$?
  errs=$(grep -Eo "ERROR SUMMARY: [0-9]+ errors" "$log" | tail -1)
  echo "$name: exit $rc, $errs, $(($(date +%s) - start)) s"
  [ $rc -ne 0 ] && status=1
done
exit $status
