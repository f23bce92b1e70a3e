#!/usr/bin/env bash
# Runs the whole test suite from a fresh machine: installs packages, builds (Release) and runs ctest.
# GESTUREGRU_REALDATA=<folder> enables the tests on real files written by other software.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/tools/setup.sh"
build=${GESTUREGRU_BUILD_DIR:-$root/build}
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release \
  -DGESTUREGRU_REALDATA_DIR="${GESTUREGRU_REALDATA:-}" >/dev/null
cmake --build "$build" -j"$(nproc)"
cd "$build"
ctest --output-on-failure -j"$(nproc)"
