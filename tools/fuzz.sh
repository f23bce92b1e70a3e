#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (-fsanitize=fuzzer,address,undefined) and runs them.
#   tools/fuzz.sh TARGET SECONDS     TARGET: bvh, c3d, audio, config, checkpoint or all
#   tools/fuzz.sh seeds              rewrites tools/fuzz/corpus/ with make-fuzz-seeds
# Each target starts from its committed seeds (tools/fuzz/corpus/<target>) plus what earlier runs
# found (<build>/fuzz-work/<target>, kept between runs); crashing inputs go to
# <build>/fuzz-artifacts/<target>/. Needs clang and libclang-rt-dev (docs/reliability.md).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${GESTUREGRU_FUZZ_BUILD_DIR:-$root/build-fuzz}
targets=(bvh c3d audio config checkpoint)

usage() {
  echo "usage: tools/fuzz.sh TARGET SECONDS   (TARGET: ${targets[*]} or all)" >&2
  echo "       tools/fuzz.sh seeds" >&2
  exit 1
}
[ $# -ge 1 ] || usage
command -v clang++ >/dev/null || { echo "fuzz.sh: clang++ not found (apt-get install clang libclang-rt-dev)" >&2; exit 1; }

configure() {
  if [ ! -f "$build/CMakeCache.txt" ]; then
    CC=clang CXX=clang++ cmake -S "$root" -B "$build" -DGESTUREGRU_FUZZ=ON -DGESTUREGRU_TESTS=OFF \
      -DGESTUREGRU_OPENMP=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" >/dev/null
  fi
}

if [ "$1" = seeds ]; then
  configure
  cmake --build "$build" -j"$(nproc)" --target make-fuzz-seeds
  rm -rf "$root/tools/fuzz/corpus"
  ASAN_OPTIONS=detect_leaks=0 "$build/fuzz/make-fuzz-seeds" "$root/tools/fuzz/corpus"
  find "$root/tools/fuzz/corpus" -type f | sort
  exit 0
fi
[ $# -eq 2 ] || usage
seconds=$2
if [ "$1" = all ]; then run=("${targets[@]}"); else run=("$1"); fi
for t in "${run[@]}"; do
  [[ " ${targets[*]} " == *" $t "* ]] || usage
done

configure
cmake --build "$build" -j"$(nproc)" --target $(printf 'fuzz-%s ' "${run[@]}")

status=0
for t in "${run[@]}"; do
  work="$build/fuzz-work/$t"
  artifacts="$build/fuzz-artifacts/$t"
  mkdir -p "$work" "$artifacts"
  echo "== fuzz-$t for $seconds s (corpus $work, seeds tools/fuzz/corpus/$t)" >&2
  # rss/malloc limits: an input must not make a reader allocate more than its size justifies.
  if ! ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
    GESTUREGRU_FUZZ_TMP=/dev/shm \
    "$build/fuzz/fuzz-$t" -max_total_time="$seconds" -rss_limit_mb=2048 -malloc_limit_mb=1024 -timeout=20 \
      -max_len=65536 -print_final_stats=1 -artifact_prefix="$artifacts/" "$work" "$root/tools/fuzz/corpus/$t" \
      2>"$build/fuzz-$t.log"; then
    status=1
    echo "fuzz-$t: FOUND A PROBLEM, see $build/fuzz-$t.log and $artifacts/" >&2
  fi
  grep -E "^(#[0-9]+.*DONE|stat::number_of_executed_units|stat::peak_rss_mb|stat::new_units_added)" \
    "$build/fuzz-$t.log" >&2 || true
  tail -n 3 "$build/fuzz-$t.log" | grep -E "cov:|ERROR|SUMMARY" >&2 || true
done
exit $status
