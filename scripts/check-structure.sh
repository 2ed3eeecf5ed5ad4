#!/usr/bin/env bash
# Structure checks that keep the code readable:
#   1. clang-format --dry-run --Werror over src/ apps/ include/ tests/ bench/ (the repository's
#      .clang-format);
#   2. clang-tidy's readability-function-cognitive-complexity over src/ and apps/ (and the headers
#      that live there): every function above the limit is printed with its figure.
# Exit status 0 when both pass, 1 otherwise.
#
# Usage: scripts/check-structure.sh [--build DIR] [--limit N] [--jobs N] [--report] [--no-format]
#   --build DIR   build tree holding compile_commands.json (default: build)
#   --limit N     cognitive-complexity limit (default: 40)
#   --jobs N      clang-tidy processes in parallel (default: 2)
#   --report      also print the ten longest and the ten most complex functions of src/ and apps/
#   --no-format   skip the clang-format check
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"

BUILD=build
LIMIT=40
JOBS=2
REPORT=0
FORMAT=1
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) BUILD="$2"; shift 2 ;;
    --limit) LIMIT="$2"; shift 2 ;;
    --jobs) JOBS="$2"; shift 2 ;;
    --report) REPORT=1; shift ;;
    --no-format) FORMAT=0; shift ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    *) echo "check-structure: unknown argument '$1'" >&2; exit 2 ;;
  esac
done

status=0

if [[ $FORMAT -eq 1 ]]; then
  echo "== clang-format (src apps include tests bench)"
  mapfile -t fmt_files < <(find src apps include tests bench -type f \( -name '*.cpp' -o -name '*.hpp' \
                             -o -name '*.h' -o -name '*.cc' \) | sort)
  if clang-format --dry-run --Werror "${fmt_files[@]}" 2> /tmp/check-structure-format.$$; then
    echo "formatted: ${#fmt_files[@]} files"
  else
    # One line per file that needs formatting, then the first diagnostics.
    grep -oE '^[^:]+\.(cpp|hpp|h|cc)' /tmp/check-structure-format.$$ | sort -u | sed 's/^/needs clang-format: /'
    status=1
  fi
  rm -f /tmp/check-structure-format.$$
fi

echo "== clang-tidy cognitive complexity (src apps, limit $LIMIT)"
if [[ ! -f "$BUILD/compile_commands.json" ]]; then
  echo "check-structure: $BUILD/compile_commands.json not found (configure the build first)" >&2
  exit 2
fi
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
# Threshold 0 on both checks: every function is reported with its complexity and its length, so
# that one pass gives both the violations and the report.
config='{CheckOptions: [{key: readability-function-cognitive-complexity.Threshold, value: 0},
                        {key: readability-function-size.LineThreshold, value: 0}]}'
find src apps -name '*.cpp' | sort |
  xargs -P "$JOBS" -I{} sh -c 'clang-tidy -p "$1" --quiet \
      --checks="-*,readability-function-cognitive-complexity,readability-function-size" \
      --config="$2" --header-filter="^$3/(src|apps)/" "$4" > "$5/$(echo "$4" | tr / _).out" 2>/dev/null || true' \
      sh "$BUILD" "$config" "$ROOT" {} "$tmp"

# Records: complexity <TAB> location <TAB> name  and  lines <TAB> location <TAB> name; a header's
# functions are reported once per translation unit that includes them, so keep one per location.
cat "$tmp"/*.out | awk -v root="$ROOT/" '
  function loc(s) { sub(root, "", s); return s }
  /warning: (function .*|lambda) has cognitive complexity of/ {
    split($0, a, ": warning: "); where = loc(a[1]);
    name = "lambda"; if (match($0, /function \x27[^\x27]*\x27/)) name = substr($0, RSTART + 10, RLENGTH - 11);
    match($0, /complexity of [0-9]+/); n = substr($0, RSTART + 14, RLENGTH - 14);
    printf "cc\t%s\t%s\t%s\n", n, where, name; next }
  /warning: function .* exceeds recommended size/ {
    split($0, a, ": warning: "); pending = loc(a[1]);
    match($0, /function \x27[^\x27]*\x27/); pname = substr($0, RSTART + 10, RLENGTH - 11); next }
  /note: [0-9]+ lines including whitespace and comments/ {
    split($0, a, ": note: "); if (loc(a[1]) == pending) {
      match($0, /note: [0-9]+ lines/); n = substr($0, RSTART + 6, RLENGTH - 12);
      printf "ln\t%s\t%s\t%s\n", n, pending, pname } }
' | sort -u > "$tmp/records"

over="$(awk -F'\t' -v lim="$LIMIT" '$1 == "cc" && $2 > lim' "$tmp/records" | sort -t$'\t' -k2,2nr)"
if [[ -n "$over" ]]; then
  echo "functions above cognitive complexity $LIMIT:"
  printf '%s\n' "$over" | awk -F'\t' '{ printf "  %4d  %-28s %s\n", $2, $4, $3 }'
  status=1
else
  echo "no function above cognitive complexity $LIMIT"
fi

if [[ $REPORT -eq 1 ]]; then
  echo "== ten longest functions (lines including whitespace and comments)"
  awk -F'\t' '$1 == "ln"' "$tmp/records" | sort -t$'\t' -k2,2nr | head -10 |
    awk -F'\t' '{ printf "  %4d  %-28s %s\n", $2, $4, $3 }'
  echo "== ten most complex functions (clang-tidy cognitive complexity)"
  awk -F'\t' '$1 == "cc"' "$tmp/records" | sort -t$'\t' -k2,2nr | head -10 |
    awk -F'\t' '{ printf "  %4d  %-28s %s\n", $2, $4, $3 }'
fi
exit $status
