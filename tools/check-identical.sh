#!/usr/bin/env bash
# Behaviour unchanged by a refactoring: every executable on fixed inputs, before and after.
#   tools/check-identical.sh run BIN_DIR OUT_DIR   the executables of BIN_DIR (e.g. build/bin of the
#                                                  old and of the new commit) -> OUT_DIR
#   tools/check-identical.sh compare DIR_A DIR_B   cmp of every file; exit 1 on any difference
# run: make-synthetic-corpus, pretrain-motion and train-speech2motion (30 steps, --threads 1, fixed
# seeds, the decoder of the first initialising the second; a --resume), predict (BVH with
# --report, .npy at batch 2, --stream as BVH and as jsonl, a missing input, a stream format
# refused), evaluate (JSON, Markdown, --summary), export-model, gesture-data (info, logmel,
# bvh2npy, npy2bvh, resample, fixbvh, cut), and every executable's --help and two --dump-config.
# The runs happen in one fixed folder (/tmp/gg-identical/work, then moved to OUT_DIR), so that
# paths written into outputs agree. compare ignores only timing: the fields "seconds",
# "elapsed_seconds" and "sequences_per_second" of train-log.jsonl and of checkpoint headers
# (a checkpoint is compared as its header without them plus the bytes of its tensors), and the
# rates, ETA and seconds per batch of the progress lines.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
mode=$1
if [ "$mode" = run ]; then
  bin=$(cd "$2" && pwd); out=$(realpath -m "$3")
  src=$root
  w=/tmp/gg-identical/work
  rm -rf "$w" && mkdir -p "$w" && cd "$w"
  log() { echo "== $*"; }
  "$bin/make-synthetic-corpus" --out corpus --takes 4 --seconds 12 --seed 3 > make-corpus.stdout 2> make-corpus.stderr
  common=(--set train.iterations=30 --set train.eval_every=10 --set train.eval_windows=4 --set train.batch_size=4
          --set model.hidden=16 --threads 1 --seed 5 --set corpus.num_validation_takes=1 --set corpus.folder=$w/corpus)
  "$bin/pretrain-motion" --config "$src/configs/mini/pretrain-motion.json" "${common[@]}" --out motion \
     > pretrain.stdout 2> pretrain.stderr
  "$bin/train-speech2motion" --config "$src/configs/mini/speech-shallow-pretrained.json" "${common[@]}" \
     --set train.init_decoder=$w/motion --out speech > speech.stdout 2> speech.stderr
  "$bin/train-speech2motion" --config "$src/configs/mini/speech-shallow-scratch.json" "${common[@]}" --set train.iterations=40 \
     --resume speech --out speech-resumed-copy > /dev/null 2>&1
  mkdir -p pred
  "$bin/predict" --model speech --out-dir pred --threads 1 --report pred/report.json corpus/*.wav > predict.stdout 2> predict.stderr
  mkdir -p pred-stream
  first_wav=corpus/$(ls corpus | grep wav | head -1)
  "$bin/predict" --model speech --threads 1 --stream --frames-unknown-ok --out pred-stream/stream.bvh < $first_wav \
     > predict-stream.stdout 2> predict-stream.stderr
  "$bin/predict" --model speech --threads 1 --stream --format jsonl < $first_wav > pred-stream/stream.jsonl 2> predict-jsonl.stderr
  "$bin/predict" --model speech --threads 2 --out-dir pred-npy --format npy --batch 2 corpus/*.wav > /dev/null 2> predict-npy.stderr
  code=0; "$bin/predict" --model speech --stream --format c3d < $first_wav > /dev/null 2> stream-c3d.stderr || code=$?; echo "exit $code" >> stream-c3d.stderr
  "$bin/evaluate" --model speech --threads 1 --windows 16 --seed 2 --out evaluate.json --markdown evaluate.md \
     > evaluate.stdout 2> evaluate.stderr
  "$bin/evaluate" --summary evaluate.json --names one --markdown summary.md > summary.stdout 2> summary.stderr
  "$bin/export-model" speech model.onnx > export.stdout 2> export.stderr
  wav=corpus/$(ls corpus | grep wav | head -1); bvh=corpus/$(ls corpus | grep bvh | head -1)
  "$bin/gesture-data" info "$wav" > info-wav.json 2> info.stderr
  "$bin/gesture-data" info "$bvh" > info-bvh.json 2>> info.stderr
  "$bin/gesture-data" logmel "$wav" logmel.npy > logmel.stdout 2>&1
  "$bin/gesture-data" bvh2npy "$bvh" motion.npy > bvh2npy.stdout 2>&1
  "$bin/gesture-data" npy2bvh motion.npy --skeleton "$bvh" back.bvh > npy2bvh.stdout 2>&1
  "$bin/gesture-data" resample "$bvh" --fps 30 resampled.bvh > resample.stdout 2>&1
  "$bin/gesture-data" fixbvh "$bvh" --fps 25 fixed.bvh > fixbvh.stdout 2>&1
  "$bin/gesture-data" cut "$wav" "$bvh" cut > cut.stdout 2>&1
  for exe in pretrain-motion train-speech2motion predict evaluate export-model gesture-data make-synthetic-corpus render-motion; do
    "$bin/$exe" --help > help-$exe.txt 2>&1
  done
  "$bin/pretrain-motion" --dump-config > dump-pretrain.json 2>&1
  "$bin/predict" --dump-config > dump-predict.json 2>&1
  code=0; "$bin/predict" --model speech --out-dir bad corpus/nonexistent.wav > bad.stdout 2> bad.stderr || code=$?; echo "exit $code" >> bad.stderr
  rm -rf "$out" && mkdir -p "$(dirname "$out")" && mv "$w" "$out"
elif [ "$mode" = compare ]; then
  a=$2; b=$3; status=0
  # Timing fields: "seconds", "elapsed*", "*_seconds" wall-clock values and the progress lines' rates.
  # Timing fields: "seconds", "elapsed_seconds", "sequences_per_second" of train-log.jsonl and the
  # checkpoint headers; the rates, ETA and seconds per batch of the progress lines.
  strip() { sed -E 's/"(seconds|elapsed_seconds|sequences_per_second)": *[-0-9.e+]+/"\1": T/g; s/[0-9.e+]+ (it\/s|seq\/s)/N \1/g; s/ETA [0-9hms.]+/ETA N/; s/[0-9.e+-]+ s for a batch/N s for a batch/' "$1"; }
  # A checkpoint as text: magic and version, its header without the timing fields, a digest of
  # its tensor bytes (the layout: docs/training.md, "Checkpoint format").
  checkpoint_text() {
    python3 - "$1" <<'PY'
import hashlib, json, struct, sys
b = open(sys.argv[1], 'rb').read()
n = struct.unpack('<Q', b[12:20])[0]
def strip(x):
    if isinstance(x, dict):
        return {k: 'T' if k in ('seconds', 'elapsed_seconds', 'sequences_per_second') else strip(v) for k, v in x.items()}
    return [strip(v) for v in x] if isinstance(x, list) else x
print(b[:12].hex()); print(json.dumps(strip(json.loads(b[20:20 + n])), sort_keys=True, indent=1))
print(hashlib.sha256(b[20 + n:-8]).hexdigest())
PY
  }
  while IFS= read -r f; do
    if [ ! -f "$b/$f" ]; then echo "only in A: $f"; status=1; continue; fi
    if ! cmp -s "$a/$f" "$b/$f"; then
      case "$f" in
        *.json|*.jsonl|*.stderr|*.stdout|*.md|*.txt)
          if diff -q <(strip "$a/$f") <(strip "$b/$f") > /dev/null; then echo "same but timing: $f"; else echo "DIFFERENT: $f"; status=1; fi ;;
        *.ckpt)
          if diff -q <(checkpoint_text "$a/$f") <(checkpoint_text "$b/$f") > /dev/null; then echo "same but timing: $f"; else echo "DIFFERENT: $f"; status=1; fi ;;
        *) echo "DIFFERENT: $f"; status=1 ;;
      esac
    fi
  done < <(cd "$a" && find . -type f | sort)
  while IFS= read -r f; do [ -f "$a/$f" ] || { echo "only in B: $f"; status=1; }; done < <(cd "$b" && find . -type f | sort)
  echo "compare: status $status"; exit $status
else
  echo "usage: tools/check-identical.sh run BIN_DIR OUT_DIR | compare DIR_A DIR_B" >&2; exit 2
fi
