#!/usr/bin/env bash
# Runs the C++ `bench` and the PyTorch reference (tools/bench/pytorch_bench.py) on the same models
# and shapes, then prints a side-by-side table with the speed-up of the C++ code.
#
#   tools/bench/compare.sh [BUILD_DIR] [extra flags for both, e.g. --iterations 3 --only shallow]
#
# A fair PyTorch needs Debian's OpenMP OpenBLAS and tcmalloc (not in tools/setup.sh: only this
# comparison needs them):  apt-get install libopenblas0-openmp libtcmalloc-minimal4
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build=${1:-$root/build}
shift || true
bench=$build/bin/bench
[[ -x $bench ]] || { echo "compare.sh: $bench not found; build it: cmake --build $build --target bench" >&2; exit 1; }

openblas_dir=/usr/lib/x86_64-linux-gnu/openblas-openmp
tcmalloc=libtcmalloc_minimal.so.4
missing=()
[[ -e $openblas_dir/libblas.so.3 ]] || missing+=(libopenblas0-openmp)
[[ $(/sbin/ldconfig -p) == *"$tcmalloc"* ]] || missing+=(libtcmalloc-minimal4)
if (( ${#missing[@]} )); then
  echo "compare.sh: PyTorch would run without OpenBLAS/tcmalloc and be unfairly slow." >&2
  echo "  install: apt-get install ${missing[*]}" >&2
  exit 1
fi

out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
echo "== C++ bench" >&2
"$bench" --out "$out/cpp.json" "$@" > /dev/null
echo "== PyTorch (OpenBLAS-OpenMP, tcmalloc)" >&2
LD_LIBRARY_PATH=$openblas_dir LD_PRELOAD=$tcmalloc \
  /usr/bin/python3 "$root/tools/bench/pytorch_bench.py" --out "$out/torch.json" "$@" > /dev/null

/usr/bin/python3 - "$out/cpp.json" "$out/torch.json" <<'PY'
import json, sys
cpp, torch = (json.load(open(p)) for p in sys.argv[1:3])
print(f"threads: C++ {cpp['threads']}, PyTorch {torch['threads']}; sgemm peak GFLOP/s: "
      f"C++/Eigen {cpp['sgemm_gflops']:.0f}, PyTorch {torch['sgemm_gflops']:.0f}")
print(f"peak RSS MB: C++ {cpp['peak_rss_mb']:.0f}, PyTorch {torch['peak_rss_mb']:.0f}")
print(f"{'case':9} {'measure':18} {'C++':>10} {'PyTorch':>10} {'speed-up':>9}")
for name, c in cpp["cases"].items():
    t = torch["cases"].get(name)
    if not t:
        continue
    for key, label in (("train_s_per_iter", "train s/iter"), ("infer_b16_s", "infer B16 s"),
                       ("infer_b1_s", "infer B1 s")):
        print(f"{name:9} {label:18} {c[key]:10.4f} {t[key]:10.4f} {t[key] / c[key]:8.2f}x")
    print(f"{name:9} {'train GFLOP/s':18} {c['train_gflops']:10.1f} {t['train_gflops']:10.1f}")
PY
