#!/usr/bin/env bash
# Runs the whole test suite from a fresh machine: installs packages, builds (Release) and runs ctest,
# then a sanitizer stage (AddressSanitizer + UndefinedBehaviorSanitizer, build-asan; see
# docs/reliability.md).
# GESTUREGRU_REALDATA=<folder> enables the tests on real files written by other software.
# GESTUREGRU_SANITIZE_STAGE: "reliability" (default: the hostile-input, kill/resume and fuzz
# regression tests and the executables they run), "all" (every test), "0" (skip).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/tools/setup.sh"
build=${GESTUREGRU_BUILD_DIR:-$root/build}
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release \
  -DGESTUREGRU_REALDATA_DIR="${GESTUREGRU_REALDATA:-}" >/dev/null
cmake --build "$build" -j"$(nproc)"
(cd "$build" && ctest --output-on-failure -j"$(nproc)")

stage=${GESTUREGRU_SANITIZE_STAGE:-reliability}
if [ "$stage" != 0 ]; then
  # -O2 keeps the training runs fast enough; -g1 gives file:line in reports at a fraction of the
  # compile time of full debug information; NDEBUG is off so Eigen's index checks run too.
  asan=${GESTUREGRU_ASAN_BUILD_DIR:-$root/build-asan}
  echo "== sanitizer stage ($stage, ASan + UBSan) in $asan" >&2
  cmake -S "$root" -B "$asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1" \
    -DGESTUREGRU_SANITIZE=ON -DGESTUREGRU_REALDATA_DIR="${GESTUREGRU_REALDATA:-}" >/dev/null
  export ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
  if [ "$stage" = all ]; then
    cmake --build "$asan" -j"$(nproc)"
    # Tests labelled 'curves' (golden loss-curve training runs) take minutes under ASan and check
    # numbers rather than memory safety: excluded.
    (cd "$asan" && ctest --output-on-failure -j"$(nproc)" -LE curves)
  else
    cmake --build "$asan" -j"$(nproc)" --target test-reliability pretrain-motion train-speech2motion predict \
      make-synthetic-corpus gesture-data
    (cd "$asan" && ctest --output-on-failure -j"$(nproc)" -L reliability)
  fi
fi
