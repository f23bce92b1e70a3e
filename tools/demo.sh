#!/usr/bin/env bash
# The main job end to end on a fresh machine, in a few minutes: installs packages, builds, generates
# the synthetic mini-corpus, pretrains the motion model, trains speech-to-motion from the pretrained
# decoder, predicts a BVH from a WAV and draws it (an MP4 with the speech, and a contact sheet of
# truth against prediction). Everything goes to ${GESTUREGRU_DEMO_DIR:-runs/demo}.
# The build folder is ${GESTUREGRU_BUILD_DIR:-build}; only the executables are built.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${GESTUREGRU_DEMO_DIR:-$root/runs/demo}
build=${GESTUREGRU_BUILD_DIR:-$root/build}
bash "$root/tools/setup.sh"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j"$(nproc)" --target make-synthetic-corpus pretrain-motion train-speech2motion predict render-motion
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
"$bin/predict" --model "$out/speech" --out-dir "$out/predicted" --preview "$val_wav"
stem=$(basename "${val_wav%.wav}")
echo "== render-motion: truth | prediction contact sheet -> $out/predicted/$stem-sheet.png"
"$bin/render-motion" --out "$out/predicted/$stem-sheet.png" --contact-sheet 6 --size 560x320 \
  --title "truth ($stem),prediction" "$out/corpus/$stem.bvh" "$out/predicted/$stem.bvh"
ls -l "$out/predicted"
if command -v blender >/dev/null 2>&1; then
  echo "== optional: Blender re-imports the BVH"
  bash "$root/tools/check-blender.sh" "$out"/predicted/*.bvh || echo "demo: Blender check failed (see above)"
fi
echo "done: predicted gesture BVH, its MP4 and a contact sheet in $out/predicted (loss curves: $out/pretrain/train-log.jsonl, $out/speech/train-log.jsonl)"
