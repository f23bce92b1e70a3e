#!/usr/bin/env bash
# The main job end to end on a fresh machine, in a few minutes: installs packages, builds, generates
# the synthetic mini-corpus, pretrains the motion model, trains speech-to-motion from the pretrained
# decoder and predicts a BVH from a WAV. Everything goes to ${GESTUREGRU_DEMO_DIR:-runs/demo}.
# The build folder is ${GESTUREGRU_BUILD_DIR:-build}; only the executables are built.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${GESTUREGRU_DEMO_DIR:-$root/runs/demo}
build=${GESTUREGRU_BUILD_DIR:-$root/build}
bash "$root/tools/setup.sh"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j"$(nproc)" --target make-synthetic-corpus pretrain-motion train-speech2motion predict
bin=$build/bin
rm -rf "$out" && mkdir -p "$out"

echo "== synthetic mini-corpus -> $out/corpus"
"$bin/make-synthetic-corpus" --out "$out/corpus" --takes 8 --seconds 60 --seed 1

echo "== pretrain-motion -> $out/pretrain"
"$bin/pretrain-motion" --config "$root/configs/mini/pretrain-motion.json" \
  --set corpus.folder="$out/corpus" --out "$out/pretrain"

echo "== train-speech2motion (shallow, decoder from pretraining) -> $out/speech"
"$bin/train-speech2motion" --config "$root/configs/mini/speech-shallow-pretrained.json" \
  --set corpus.folder="$out/corpus" --init-decoder "$out/pretrain" --out "$out/speech"

echo "== predict (a held-out take's speech) -> $out/predicted"
val_wav=$(ls "$out"/corpus/*.wav | tail -n 1)
"$bin/predict" --model "$out/speech" --out-dir "$out/predicted" "$val_wav"
ls -l "$out/predicted"
if command -v blender >/dev/null 2>&1; then
  echo "== optional: Blender re-imports the BVH"
  bash "$root/tools/check-blender.sh" "$out"/predicted/*.bvh || echo "demo: Blender check failed (see above)"
fi
echo "done: predicted gesture BVH in $out/predicted (loss curves: $out/pretrain/train-log.jsonl, $out/speech/train-log.jsonl)"
