#!/usr/bin/env bash
# The contact cleanup's cost on real motion (docs/design-notes.md, "Contact cleanup"): applies
# the cleanup to SAMP's own takes, every contact label on as the shipped models predict them
# (bench/cleanup_real), and compares them with the takes as they were (`waymark eval`, FD
# every 10th frame). A cleanup that changes nothing would give FD 0 and SAMP's own foot
# sliding (0.184 cm/frame); FD between two real halves of SAMP is printed beside it.
#   Usage: [OUT=out/cleanup-real] scripts/benchmark-cleanup.sh [BUILD_DIR] [-- cleanup_real options]
#   e.g.   scripts/benchmark-cleanup.sh build -- --max-speed 0.5
# Writes OUT/motions, OUT/eval.json and prints one line. Needs jq and ../shared/data; about a
# minute on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
B=$(realpath "${1:-build}")
shift $(($# < 1 ? $# : 1))
[ "${1:-}" = "--" ] && shift
OUT=${OUT:-out/cleanup-real}
SAMP=../shared/data/samp
[ -d "$SAMP/motions" ] || { echo "benchmark-cleanup: $SAMP/motions: not found (the SAMP data beside the checkout)" >&2; exit 1; }
for f in "$B/bench/cleanup_real" "$B/waymark"; do
  [ -x "$f" ] || { echo "benchmark-cleanup: $f: not built (cmake --build $B)" >&2; exit 1; }
done
rm -rf "$OUT"
"$B/bench/cleanup_real" "$SAMP" "$OUT" "$@"
"$B/waymark" -q eval --reference "$SAMP" --generated "$OUT" --fd-stride 10 --json > "$OUT/eval.json"
jq -r --arg opts "${*:-defaults}" '"cleanup of SAMP (\($opts)): FD vs SAMP \(.generated.fd) (legs \(.fd_parts[] | select(.part == "legs") | .generated); two real halves \(.fd_reference_halves), legs \(.fd_parts[] | select(.part == "legs") | .reference_halves)), foot sliding \(.generated.foot_sliding_cm) cm/frame (as recorded \(.reference.foot_sliding_cm))"' "$OUT/eval.json"
