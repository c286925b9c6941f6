#!/usr/bin/env bash
# Builds the C ABI (libcesmpc.so), compiles the C and C++ examples and the C test with
# the system compiler against the checked-in header, and runs them.
# Usage: crates/capi/examples/run.sh (from anywhere)
set -euo pipefail
cd "$(dirname "$0")/../../.."
cargo build --release -p cesmpc-capi
out=target/capi-examples
mkdir -p "$out"
for src in crates/capi/examples/c/*.c; do
  name=$(basename "$src" .c)
  cc -std=c11 -D_DEFAULT_SOURCE -Wall -Wextra -Werror -O2 -I crates/capi/include -I crates/capi/examples "$src" \
    -L target/release -lcesmpc -lm -o "$out/$name"
  echo "== $name"
  LD_LIBRARY_PATH=target/release "$out/$name"
done
for src in crates/capi/examples/cpp/*.cpp; do
  name=$(basename "$src" .cpp)
  c++ -std=c++17 -Wall -Wextra -Werror -O2 -I crates/capi/include -I crates/capi/examples "$src" -L target/release -lcesmpc -o "$out/$name"
  echo "== $name"
  LD_LIBRARY_PATH=target/release "$out/$name"
done
