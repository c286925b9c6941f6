#!/usr/bin/env bash
# Runs every shipped scenario, every shipped sweep and the reproduction into
# OUT (a fresh folder), with the xtask binary already built in release mode,
# so that two captures (before and after a change) can be compared with
# tools/compare-outputs.py and a plain diff of the tables.
# Usage: tools/capture-outputs.sh OUT (XTASK=path picks another built binary)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: tools/capture-outputs.sh OUT}
mkdir -p "$out"
bin=${XTASK:-target/release/xtask}
for s in scenarios/*.toml scenarios/reproduction/*.toml; do
  name=$(basename "$s" .toml)
  "$bin" run "$s" --out "$out/run/$name" > "$out/run-$name.txt"
done
for s in scenarios/sweeps/*.toml; do
  name=$(basename "$s" .toml)
  "$bin" sweep "$s" --out "$out/sweep/$name" > "$out/sweep-$name.txt" 2>&1
  # Sorted by point index for comparison (a sweep now sorts them itself;
  # older binaries wrote them in completion order).
  f="$out/sweep/$name/results.csv"
  { head -n 1 "$f"; tail -n +2 "$f" | sort -s -t, -k1,1n; } > "$f.sorted" && mv "$f.sorted" "$f"
done
cp docs/reproduction.md "$out/reproduction.md"
"$bin" reproduce --out "$out/reproduction" --doc "$out/reproduction.md" --img "$out/img" > "$out/reproduce.txt"
