#!/usr/bin/env bash
# Re-blesses the golden loss curves tests/golden/<config>.json on purpose: after a change that is
# meant to move the training curves (a new initialisation, a config change, a fixed bug), this
# trains every configs/mini/ config exactly as the curves test does (fresh synthetic corpus,
# --threads 1) and writes the curves instead of comparing them. Review `git diff tests/golden`
# and commit the new curves with the change that explains them.
# Usage: tools/bless_golden_curves.sh   (build folder: ${GESTUREGRU_BUILD_DIR:-build})
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${GESTUREGRU_BUILD_DIR:-$root/build}
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j"$(nproc)" --target test-curves make-synthetic-corpus pretrain-motion train-speech2motion
GESTUREGRU_BLESS_GOLDEN=1 GESTUREGRU_BIN_DIR="$build/bin" "$build/test-curves"
git -C "$root" diff --stat -- tests/golden || true
echo "bless: golden curves written to $root/tests/golden; check them, then run $build/test-curves"
