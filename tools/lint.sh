#!/usr/bin/env bash
# Formatting and lints of both Cargo workspaces: the root one and the Python
# package's (python/, its own workspace, which `cargo fmt --all` at the root
# does not reach), as CI checks them. The Python package's clippy shares the
# root's target folder.
# Usage: tools/lint.sh          (check, as CI does)
#        tools/lint.sh --fix    (format both workspaces first, then check)
set -euo pipefail
cd "$(dirname "$0")/.."

if [[ "${1:-}" == "--fix" ]]; then
  cargo fmt --all
  cargo fmt --manifest-path python/Cargo.toml
elif [[ $# -gt 0 ]]; then
  echo "usage: tools/lint.sh [--fix]" >&2
  exit 2
fi

cargo fmt --all -- --check
cargo fmt --manifest-path python/Cargo.toml -- --check
cargo clippy --workspace --all-targets --release -- -D warnings
CARGO_TARGET_DIR="$PWD/target" cargo clippy --manifest-path python/Cargo.toml --release -- -D warnings
