#!/usr/bin/env bash
# Compares two captures of tools/capture-outputs.sh: every CSV value (logs,
# metrics.csv, sweep results.csv) by tools/compare-outputs.py, and the
# printed tables, the reproduction tables and the sweep reports as text with
# the wall-clock figures masked (step times, wall times, "(7.5 s)"), and the
# figures (SVG and PNG) byte for byte.
# Usage: tools/compare-captures.sh BEFORE AFTER
set -uo pipefail
cd "$(dirname "$0")/.."
before=${1:?usage: tools/compare-captures.sh BEFORE AFTER}
after=${2:?usage: tools/compare-captures.sh BEFORE AFTER}
status=0
masked=$(mktemp -d)
trap 'rm -rf "$masked"' EXIT
python3 tools/compare-outputs.py "$before" "$after" || status=1
for f in "$before"/*.txt "$before"/reproduction.md; do
  name=$(basename "$f")
  python3 tools/mask-timing.py "$before" < "$f" > "$masked/before-$name"
  python3 tools/mask-timing.py "$after" < "$after/$name" > "$masked/after-$name"
  if ! cmp -s "$masked/before-$name" "$masked/after-$name"; then
    echo "text differs beyond timing: $name"
    status=1
  fi
done
# The figures as SVG text and PNG files, byte for byte (a sweep's heatmaps too: their
# cells are drawn in point order since results.csv is sorted; a capture of
# an older binary, which drew them in completion order, needs
# COMPARE_HEATMAPS=0).
for f in $(cd "$before" && find . \( -name '*.svg' -o -name '*.png' \) $([ "${COMPARE_HEATMAPS:-1}" = 0 ] && echo "! -name heatmap-*") | sort); do
  if ! cmp -s "$before/$f" "$after/$f"; then
    echo "figure differs: $f"
    status=1
  fi
done
exit $status
