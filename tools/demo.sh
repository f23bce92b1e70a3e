#!/usr/bin/env bash
# The main job end to end on a fresh machine, in a few minutes:
#
#   tools/demo.sh [CORPUS]
#
# installs packages, builds, trains speech-to-motion with the recommended mini config
# (configs/mini/recommended-speech-shallow.json, docs/realism.md), predicts the held-out takes'
# speech as whole BVH takes, draws them (an MP4 with the speech per take, and a contact sheet of
# truth against prediction) and prints the whole-take realism numbers of what it predicted.
# CORPUS: a folder of paired WAV + BVH takes (same file stem, or a corpus.json manifest), the last
# two (by name) held out, e.g. the real ZEGGS corpus of tools/make-real-corpus.sh; without it, the
# synthetic mini-corpus (8 takes of 60 s, with pauses as live speech has them: --varied-pauses).
# It also predicts a minute of digital silence and 30 s of full-scale white noise and fails (exit
# 1) when either motion leaves the pose range (docs/realism.md). Everything goes to
# ${GESTUREGRU_DEMO_DIR:-runs/demo}; the build folder is ${GESTUREGRU_BUILD_DIR:-build} (only the
# executables are built).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${GESTUREGRU_DEMO_DIR:-$root/runs/demo}
build=${GESTUREGRU_BUILD_DIR:-$root/build}
user_corpus=${1:-}
if [ -n "$user_corpus" ]; then
  [ -d "$user_corpus" ] || { echo "demo: corpus folder '$user_corpus' does not exist" >&2; exit 1; }
  user_corpus=$(cd "$user_corpus" && pwd)
fi
bash "$root/tools/setup.sh"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j"$(nproc)" --target make-synthetic-corpus train-speech2motion predict evaluate render-motion
bin=$build/bin
rm -rf "$out" && mkdir -p "$out"

if [ -n "$user_corpus" ]; then
  corpus=$user_corpus
  echo "== corpus: $corpus"
else
  corpus=$out/corpus
  echo "== synthetic mini-corpus -> $corpus"
  "$bin/make-synthetic-corpus" --out "$corpus" --takes 8 --seconds 60 --seed 1 --varied-pauses
fi

echo "== train-speech2motion (recommended mini config) -> $out/speech"
"$bin/train-speech2motion" --config "$root/configs/mini/recommended-speech-shallow.json" \
  --set corpus.folder="$corpus" --out "$out/speech"

# The held-out takes: the last two WAVs by name (the corpus's default split).
mapfile -t held_out < <(ls "$corpus"/*.wav | sort | tail -n 2)
echo "== predict (the held-out takes' speech) -> $out/predicted"
"$bin/predict" --model "$out/speech" --out-dir "$out/predicted" --preview --report "$out/predicted/report.json" \
  "${held_out[@]}"
for wav in "${held_out[@]}"; do
  stem=$(basename "${wav%.*}")
  if [ -f "$corpus/$stem.bvh" ]; then
    echo "== render-motion: truth | prediction contact sheet -> $out/predicted/$stem-sheet.png"
    "$bin/render-motion" --out "$out/predicted/$stem-sheet.png" --contact-sheet 6 --size 560x320 \
      --title "truth ($stem),prediction" "$corpus/$stem.bvh" "$out/predicted/$stem.bvh"
  fi
done

# A minute of digital silence (16 kHz 16-bit mono WAV of zeros): the speaker must come to rest; 30 s
# of full-scale white noise (random 16-bit samples): the body must stay in range.
le16() { printf "\\x$(printf %02x $(($1 & 255)))\\x$(printf %02x $((($1 >> 8) & 255)))"; }
le32() { le16 $(($1 & 65535)); le16 $((($1 >> 16) & 65535)); }
wav16k() {  # wav16k SECONDS SOURCE OUT: a 16 kHz 16-bit mono WAV of SECONDS s of bytes from SOURCE
  local bytes=$(($1 * 16000 * 2))
  { printf 'RIFF'; le32 $((36 + bytes)); printf 'WAVEfmt '; le32 16; le16 1; le16 1; le32 16000; le32 32000
    le16 2; le16 16; printf 'data'; le32 $bytes; head -c $bytes "$2"; } > "$3"
}
wav16k 60 /dev/zero "$out/silence.wav"
wav16k 30 /dev/urandom "$out/noise.wav"
failed=0
for input in silence noise; do
  mkdir -p "$out/$input"
  echo "== predict ($input) -> $out/$input"
  "$bin/predict" --model "$out/speech" --out-dir "$out/$input" --report "$out/$input/report.json" "$out/$input.wav" \
    2> "$out/$input/predict.log"
  line=$(grep 'realism of' "$out/$input/predict.log")
  echo "$line"
  grep 'predict: input' "$out/$input/predict.log" || true
  "$bin/render-motion" --out "$out/$input/sheet.png" --contact-sheet 6 --size 560x320 --title "from $input" \
    "$out/$input/$input.bvh"
  # "in range A % (worst 10 s segment B % ...": at least 99 % and 97 %, as for speech.
  if ! echo "$line" | awk '{ for (i = 1; i <= NF; i++) { if ($i == "range") a = $(i + 1); if ($i == "segment") b = $(i + 1) } }
                           END { exit !(a >= 99 && b >= 97) }'; then
    echo "demo: predicted from $input the motion leaves the pose range (targets: 99 % of frames, 97 % in the" \
      "worst 10 s; docs/realism.md)" >&2
    failed=1
  fi
done
[ "$failed" = 0 ] || exit 1

echo "== evaluate (held-out takes: window metrics, whole-take realism) -> $out/evaluation.md"
"$bin/evaluate" --model "$out/speech" --corpus "$corpus" --quiet --out "$out/evaluation.json" \
  --markdown "$out/evaluation.md"
sed -n '/realism/,$p' "$out/evaluation.md" | head -n 40
ls -l "$out/predicted"
if command -v blender >/dev/null 2>&1; then
  echo "== optional: Blender re-imports the BVH"
  bash "$root/tools/check-blender.sh" "$out"/predicted/*.bvh || echo "demo: Blender check failed (see above)"
fi
echo "done: predicted gesture BVH, MP4 and contact sheets in $out/predicted, report $out/evaluation.md" \
  "(loss curve: $out/speech/train-log.jsonl)"
