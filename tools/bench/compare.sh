#!/usr/bin/env bash
# Runs the C++ `bench` and the PyTorch reference (tools/bench/pytorch_bench.py) on the same models
# and shapes, then prints a side-by-side table with the speed-up of the C++ code, the achieved
# GFLOP/s against each side's sgemm peak, each case's own peak RSS, and the C++-only pipeline lines
# (predict real-time factor on a long WAV, log-mel extraction, long-BVH loading).
#
#   tools/bench/compare.sh [BUILD_DIR] [flags for both, e.g. --iterations 3 --only shallow,predict]
#
# The flags go to both programs (pytorch_bench.py accepts and ignores the C++-only ones:
# --predict-minutes, --bvh-frames, --temp-dir, and the case names predict, logmel, bvh). A quick run:
#   tools/bench/compare.sh build --iterations 1 --skip deep --predict-minutes 1 --bvh-frames 20000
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
print(f"CPU: {cpp.get('cpu', '?')}; C++ {cpp.get('kernels', 'kernels ?')}")
print(f"threads: C++ {cpp['threads']}, PyTorch {torch['threads']}; FTZ+DAZ: C++ "
      f"{cpp['float_mode']['flush_denormals']}, PyTorch {torch['float_mode']['flush_denormals']}")
print(f"sgemm peak GFLOP/s (2048^3, best of 3, same run): C++/Eigen {cpp['sgemm_gflops']:.0f}, "
      f"PyTorch/BLAS {torch['sgemm_gflops']:.0f}")
# The training cases' peaks side by side (predict / logmel / bvh have no PyTorch counterpart).
if cpp["cases"] and torch["cases"]:
    cpp_peak = max(c["peak_rss_mb"] for c in cpp["cases"].values())
    torch_peak = max(c["peak_rss_mb"] for c in torch["cases"].values())
    print(f"peak RSS MB (largest model case; each case in its own process): C++ {cpp_peak:.0f}, "
          f"PyTorch {torch_peak:.0f}")
if cpp["cases"]:
    print(f"{'case':9} {'measure':18} {'C++':>10} {'PyTorch':>10} {'speed-up':>9}")
for name in ("shallow", "pretrain", "deep"):
    c, t = cpp["cases"].get(name), torch["cases"].get(name)
    if not c or not t:
        continue
    for key, label in (("train_s_per_iter", "train s/iter"), ("infer_b16_s", "infer B16 s"),
                       ("infer_b1_s", "infer B1 s")):
        print(f"{name:9} {label:18} {c[key]:10.4f} {t[key]:10.4f} {t[key] / c[key]:8.2f}x")
    for key, label in (("train_gflops", "train GFLOP/s"), ("infer_b16_gflops", "infer B16 GFLOP/s")):
        print(f"{name:9} {label:18} {c[key]:10.1f} {t[key]:10.1f}   (of sgemm peak: C++ "
              f"{100 * c[key] / cpp['sgemm_gflops']:.0f}%, PyTorch {100 * t[key] / torch['sgemm_gflops']:.0f}%)")
    print(f"{name:9} {'peak RSS MB':18} {c['peak_rss_mb']:10.0f} {t['peak_rss_mb']:10.0f}")
p = cpp.get("predict")
if p:
    print(f"predict (C++ only): {p['audio_seconds']:.0f} s of {p['sample_rate'] / 1000:g} kHz audio, paper-size "
          f"{p['arrangement']} model (H {p['hidden']}, {p['encoder_steps']} -> {p['decoder_steps']}, hop {p['hop']}, "
          f"{p['windows']} windows, {p['model_frames']} frames)")
    print(f"  end to end (read WAV, log-mel, model, BVH write): {p['end_to_end_s']:.2f} s = "
          f"{p['end_to_end_rtf']:.1f}x real time")
    print(f"  model only (Predictor::predict on the features):  {p['model_s']:.2f} s = {p['model_rtf']:.1f}x real time")
    print(f"  parts: read_audio {p['read_audio_s']:.3f} s ({p['wav_mb']:.0f} MB WAV), log-mel {p['logmel_s']:.3f} s, "
          f"BVH write {p['write_bvh_s']:.3f} s ({p['bvh_mb']:.1f} MB)")
    print(f"  peak RSS: {p['end_to_end_peak_rss_mb']:.0f} MB through the end-to-end run (model set-up included), "
          f"{p['peak_rss_mb']:.0f} MB with the parts")
m = cpp.get("logmel")
if m:
    print(f"logmel (C++ only): {m['audio_seconds']:.0f} s of {m['sample_rate'] / 1000:g} kHz audio, {m['frames']} "
          f"frames x {m['bands']} bands: LogMelExtractor::compute {m['compute_s']:.3f} s = {m['compute_rtf']:.0f}x "
          f"real time; read_audio {m['read_audio_s']:.3f} s = {m['read_audio_rtf']:.0f}x; peak RSS "
          f"{m['peak_rss_mb']:.0f} MB")
s = cpp.get("subnormal")
if s:
    print(f"subnormal (C++ only): without FTZ+DAZ a product on subnormal operands is "
          f"{s['slowdown_subnormal_product']:.1f}x and the encoder backward {s['slowdown_encoder_backward']:.1f}x slower")
b = cpp.get("bvh")
if b:
    print(f"bvh (C++ only): {b['frames']} frames x {b['channels']} channels, {b['mb']:.1f} MB: read_bvh {b['read_s']:.3f} s "
          f"= {b['read_mb_per_s']:.0f} MB/s, {b['read_frames_per_s']:.0f} frames/s; expmap encode {b['encode_s']:.3f} s "
          f"= {b['encode_frames_per_s']:.0f} frames/s; peak RSS {b['peak_rss_mb']:.0f} MB")
PY
