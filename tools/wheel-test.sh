#!/usr/bin/env bash
# The Python package as a wheel: builds it with pip's PEP 517
# build (maturin, the package's build backend; the workspace's target folder,
# so that it reuses the extension `pip install` just built), installs it into
# a fresh venv whose PATH has no Rust toolchain (no cargo, no rustc: a
# source build would fail), and from another folder imports it and steps a
# controller. Needs target/py-venv (made by .ci/run) and numpy from the
# package registry; the wheel links the system's OpenBLAS, as the extension
# built by pip does.
# Usage: tools/wheel-test.sh
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD
out=$repo/target/wheel-test
rm -rf "$out"
mkdir -p "$out/dist"

start=$(date +%s)
CARGO_TARGET_DIR="$repo/target" target/py-venv/bin/pip wheel --no-deps -q ./python -w "$out/dist"
wheel=$(ls "$out"/dist/cesmpc-*.whl)
echo "wheel-test: built $(basename "$wheel") ($(du -h "$wheel" | cut -f1)) in $(($(date +%s) - start)) s"

python3 -m venv "$out/venv"
toolless_path=/usr/local/bin:/usr/bin:/bin
if env PATH="$toolless_path" sh -c 'command -v cargo || command -v rustc' >/dev/null; then
  echo "wheel-test: FAILED: a Rust toolchain is on $toolless_path" >&2
  exit 1
fi
env -u CARGO_TARGET_DIR PATH="$toolless_path" "$out/venv/bin/pip" install -q "$wheel"
cd "$out"
env PATH="$toolless_path" "$out/venv/bin/python" - <<'EOF'
import numpy as np

import cesmpc

assert "wheel-test/venv" in cesmpc.__file__, cesmpc.__file__
controller = cesmpc.Controller.new(cesmpc.PAPER_ARM, {"kind": "ctc", "kp": 100.0, "kd": 20.0}, torque_limit=[10.0, 1.0])
window = {"q": np.array([[0.5, 1.0]]), "qd": np.zeros((1, 2)), "qdd": np.zeros((1, 2)),
          "position": np.array([[0.2, 0.3]]), "tangent": np.array([[1.0, 0.0]])}
torque, _ = controller.step(0, np.array([0.4, 1.1]), np.zeros(2), window)
assert np.all(np.isfinite(torque))
print(f"wheel-test: imported {cesmpc.__file__} without a toolchain; a step gave {torque} N m")
EOF
