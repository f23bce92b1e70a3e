#!/usr/bin/env bash
# Runs the paper's experiment grid and writes a report folder:
#   motion pretraining; shallow and deep speech-to-motion with the pretrained decoder and without
#   pretraining; the deep model with the pretrained decoder frozen. Then evaluates every model
#   (evaluate, docs/evaluation.md) and draws the paper's figures with gnuplot.
#
# Usage: tools/reproduce-paper.sh [CORPUS] [OUT] [--scale paper|mini] [--bin DIR] [--threads N]
#                                 [--windows N] [--seed K]
#                                 [--slurm [--nodes N] [--ranks-per-node R] [--time T] [--partition P]]
#   CORPUS   corpus folder (takes + manifest). With --scale mini, when it is omitted or does not
#            exist, make-synthetic-corpus writes one there (default OUT/synthetic-corpus).
#   OUT      report folder (default: runs/reproduce-<scale>)
#   --scale  paper: configs/*.json (1024 units, 100k steps each: days on a CPU);
#            mini:  configs/mini/*.json (64 units, 300 steps: a few minutes in total)
#   --bin    folder of the built executables (default: $GESTUREGRU_BIN_DIR or build/bin)
#   --slurm  write the grid as Slurm jobs instead of running it (docs/cluster.md): OUT/slurm/<name>.sbatch
#            per training run (data-parallel under mpirun on --nodes N (1) x --ranks-per-node R (1)
#            ranks, --threads each, --time T (48:00:00), --partition P), report.sbatch (this script
#            again: it keeps the trained runs and evaluates) and submit.sh, which submits them with
#            the dependencies (speech runs after pretraining, the report after all). Nothing trains.
# Runs whose folder already holds checkpoint-latest.ckpt are kept, not retrained (delete the
# folder to retrain). Every model is evaluated in its final state (checkpoint-latest). Output:
#   OUT/runs/<name>/            training runs (train-log.jsonl, checkpoints)
#   OUT/eval/<name>.json, .md   evaluation reports; <name>-window.tsv joint angles of the window
#                               that moves most (Figure 5)
#   OUT/summary.md              every model's metrics and baselines, with the figures
#   OUT/figures/*.png           fig2-pretraining, fig3-speech-pretrained, fig4-frozen-and-scratch,
#                               fig-pretrained-vs-scratch, fig5-angles; sheet-<name>.png contact
#                               sheets (render-motion) of the corpus's last take: truth | prediction
set -euo pipefail

root="$(cd "$(dirname "$0")/.." && pwd)"
scale=mini
bin="${GESTUREGRU_BIN_DIR:-$root/build/bin}"
threads=0
windows=64
seed=1
slurm=0
nodes=1
ranks_per_node=1
time_limit=48:00:00
partition=""
positional=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --scale) scale="$2"; shift 2 ;;
    --bin) bin="$2"; shift 2 ;;
    --threads) threads="$2"; shift 2 ;;
    --windows) windows="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --slurm) slurm=1; shift ;;
    --nodes) nodes="$2"; shift 2 ;;
    --ranks-per-node) ranks_per_node="$2"; shift 2 ;;
    --time) time_limit="$2"; shift 2 ;;
    --partition) partition="$2"; shift 2 ;;
    -h|--help) sed -n '2,28p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "reproduce-paper.sh: unknown option '$1'" >&2; exit 1 ;;
    *) positional+=("$1"); shift ;;
  esac
done
case "$scale" in
  paper) configs="$root/configs" ;;
  mini) configs="$root/configs/mini" ;;
  *) echo "reproduce-paper.sh: --scale must be paper or mini" >&2; exit 1 ;;
esac
corpus="${positional[0]:-}"
out="${positional[1]:-runs/reproduce-$scale}"
for exe in pretrain-motion train-speech2motion evaluate; do
  [[ -x "$bin/$exe" ]] || { echo "reproduce-paper.sh: '$bin/$exe' not found; build first or pass --bin DIR" >&2; exit 1; }
done
mkdir -p "$out"/{runs,eval,figures,logs}

if [[ -z "$corpus" || ( $scale == mini && ! -e "$corpus" ) ]]; then
  [[ $scale == mini ]] || { echo "reproduce-paper.sh: --scale paper needs a CORPUS folder" >&2; exit 1; }
  [[ -x "$bin/make-synthetic-corpus" ]] || { echo "reproduce-paper.sh: '$bin/make-synthetic-corpus' not found" >&2; exit 1; }
  corpus="${corpus:-$out/synthetic-corpus}"
  echo "== synthetic corpus in $corpus"
  "$bin/make-synthetic-corpus" --out "$corpus"
fi
[[ -d "$corpus" ]] || { echo "reproduce-paper.sh: corpus folder '$corpus' not found" >&2; exit 1; }

if [[ $slurm == 1 ]]; then
  # Absolute paths: the jobs run wherever Slurm starts them (a shared file system is assumed).
  abs() { (cd "$(dirname "$1")" && echo "$(pwd)/$(basename "$1")"); }
  corpus=$(abs "$corpus"); out=$(abs "$out"); bin=$(abs "$bin")
  mkdir -p "$out/slurm"
  ranks=$((nodes * ranks_per_node))
  job() {  # job NAME EXECUTABLE [ARGS...]: OUT/slurm/NAME.sbatch
    local name="$1" exe="$2"; shift 2
    local run="$out/runs/$name"
    {
      echo "#!/usr/bin/env bash"
      echo "#SBATCH --job-name=gg-$name"
      echo "#SBATCH --nodes=$nodes"
      echo "#SBATCH --ntasks-per-node=$ranks_per_node"
      [[ $threads -gt 0 ]] && echo "#SBATCH --cpus-per-task=$threads"
      echo "#SBATCH --time=$time_limit"
      [[ -n "$partition" ]] && echo "#SBATCH --partition=$partition"
      echo "#SBATCH --output=$out/logs/$name-%j.log"
      echo "#SBATCH --signal=B:TERM@300"
      echo "#SBATCH --requeue"
      echo "# $ranks ranks share each global batch of train.batch_size windows (the same run as one process)."
      echo "# Five minutes before the time limit, on scancel or on preemption the ranks checkpoint and end"
      echo "# with 130; submitting this script again (or Slurm's requeue) continues the run with --resume."
      echo "set -u"
      echo "if [[ -f '$run/checkpoint-latest.ckpt' ]]; then"
      echo "  args=(--resume '$run')"
      echo "else"
      printf '  args=(--config %q --set %q --out %q' "$configs/$name.json" "corpus.folder=$corpus" "$run"
      for a in "$@"; do printf ' %q' "$a"; done
      echo ")"
      echo "fi"
      echo "mpirun -np $ranks '$bin/$exe' "'"${args[@]}"'" --threads $threads --quiet &"
      echo "pid=\$!"
      echo "trap 'kill -TERM \$pid' TERM INT"
      echo "wait \$pid; code=\$?"
      echo "[[ \$code -gt 128 ]] && { wait \$pid; code=\$?; }"
      echo "exit \$code"
    } > "$out/slurm/$name.sbatch"
  }
  pretrained="$out/runs/pretrain-motion"
  job pretrain-motion pretrain-motion
  job speech-shallow-pretrained train-speech2motion --init-decoder "$pretrained"
  job speech-deep-pretrained train-speech2motion --init-decoder "$pretrained"
  job speech-deep-frozen train-speech2motion --init-decoder "$pretrained"
  job speech-shallow-scratch train-speech2motion
  job speech-deep-scratch train-speech2motion
  {
    echo "#!/usr/bin/env bash"
    echo "#SBATCH --job-name=gg-report"
    echo "#SBATCH --nodes=1"
    echo "#SBATCH --time=04:00:00"
    [[ -n "$partition" ]] && echo "#SBATCH --partition=$partition"
    echo "#SBATCH --output=$out/logs/report-%j.log"
    echo "# Every run is trained: this evaluates them and draws the figures (OUT/summary.md)."
    printf 'exec %q %q %q --scale %q --bin %q --threads %q --windows %q --seed %q\n' \
      "$root/tools/reproduce-paper.sh" "$corpus" "$out" "$scale" "$bin" "$threads" "$windows" "$seed"
  } > "$out/slurm/report.sbatch"
  {
    echo "#!/usr/bin/env bash"
    echo "# Submits the grid: pretraining, the speech runs after it, the report after all."
    echo "set -euo pipefail"
    echo "cd '$out/slurm'"
    echo "pre=\$(sbatch --parsable pretrain-motion.sbatch)"
    echo "after=()"
    echo "for name in speech-shallow-pretrained speech-deep-pretrained speech-deep-frozen; do"
    echo "  after+=(\$(sbatch --parsable --dependency=afterok:\$pre \$name.sbatch))"
    echo "done"
    echo "for name in speech-shallow-scratch speech-deep-scratch; do after+=(\$(sbatch --parsable \$name.sbatch)); done"
    echo "ids=\$(IFS=:; echo \"\$pre:\${after[*]}\")"
    echo "sbatch --dependency=afterok:\$ids report.sbatch"
  } > "$out/slurm/submit.sh"
  chmod +x "$out/slurm/submit.sh"
  echo "reproduce-paper.sh: Slurm jobs in $out/slurm ($ranks ranks per training run); submit with bash $out/slurm/submit.sh"
  exit 0
fi

SECONDS=0
train() {  # train NAME EXECUTABLE [ARGS...]
  local name="$1" exe="$2"; shift 2
  local run="$out/runs/$name"
  if [[ -f "$run/checkpoint-latest.ckpt" ]]; then
    echo "== $name: kept (already trained in $run)"
    return
  fi
  echo "== $name: training ($exe, log in $out/logs/$name.log)"
  local t0=$SECONDS
  "$bin/$exe" --config "$configs/$name.json" --set "corpus.folder=$corpus" --out "$run" \
    --threads "$threads" "$@" > "$out/logs/$name.log" 2>&1 \
    || { echo "reproduce-paper.sh: $name failed; see $out/logs/$name.log" >&2; tail -5 "$out/logs/$name.log" >&2; exit 3; }
  echo "   done in $((SECONDS - t0)) s"
}

pretrained="$out/runs/pretrain-motion"
train pretrain-motion pretrain-motion
train speech-shallow-pretrained train-speech2motion --init-decoder "$pretrained"
train speech-deep-pretrained train-speech2motion --init-decoder "$pretrained"
train speech-deep-frozen train-speech2motion --init-decoder "$pretrained"
train speech-shallow-scratch train-speech2motion
train speech-deep-scratch train-speech2motion

names=(pretrain-motion speech-shallow-pretrained speech-deep-pretrained speech-deep-frozen speech-shallow-scratch speech-deep-scratch)
reports=()
for name in "${names[@]}"; do
  echo "== $name: evaluating"
  # The final state, as the paper compares models after their full training; checkpoint-best was
  # picked on 8 random windows per evaluation, which at mini scale is mostly noise.
  "$bin/evaluate" --model "$out/runs/$name/checkpoint-latest.ckpt" --corpus "$corpus" --windows "$windows" --seed "$seed" \
    --threads "$threads" --out "$out/eval/$name.json" --markdown "$out/eval/$name.md" \
    --dump-window "$out/eval/$name-window.tsv" --dump-window-index -1 --quiet
  reports+=("$out/eval/$name.json")
done

echo "== figures"
plot="$root/tools/plot-losses"
r="$out/runs"
f="$out/figures"
"$plot" --out "$f/fig2-pretraining.png" --title "Figure 2: motion pretraining ($scale scale)" --baseline \
  "$r/pretrain-motion=pretraining"
"$plot" --out "$f/fig3-speech-pretrained.png" --title "Figure 3: speech to motion after pretraining ($scale scale)" \
  "$r/speech-shallow-pretrained=shallow" "$r/speech-deep-pretrained=deep"
"$plot" --out "$f/fig4-frozen-and-scratch.png" --title "Figure 4 ($scale scale)" \
  --panel "deep, pretrained decoder frozen" "$r/speech-deep-frozen=deep, frozen decoder" \
  --panel "without pretraining" "$r/speech-shallow-scratch=shallow" "$r/speech-deep-scratch=deep"
"$plot" --out "$f/fig-pretrained-vs-scratch.png" --title "Pretrained decoder vs random initialisation ($scale scale)" \
  --panel "shallow" "$r/speech-shallow-pretrained=pretrained" "$r/speech-shallow-scratch=not pretrained" \
  --panel "deep" "$r/speech-deep-pretrained=pretrained" "$r/speech-deep-scratch=not pretrained"
"$root/tools/plot_angles.sh" "$out/eval/speech-deep-pretrained-window.tsv" "$f/fig5-angles.png" \
  "Figure 5 style: deep speech-to-motion model (pretrained), true (solid) vs predicted (dashed)"

# Contact sheets: the corpus's last take (a validation take of the mini split) drawn true beside
# each speech model's prediction of it, 6 frames. Skipped with a message when a tool is missing.
sheets=()
wav=$(ls "$corpus"/*.wav 2>/dev/null | tail -n 1 || true)
if [[ -n "$wav" && -f "${wav%.*}.bvh" && -x "$bin/predict" && -x "$bin/render-motion" ]]; then
  stem=$(basename "${wav%.*}")
  for name in "${names[@]:1}"; do
    if "$bin/predict" --model "$out/runs/$name/checkpoint-latest.ckpt" --out-dir "$out/predicted/$name" \
         --threads "$threads" --quiet "$wav" >> "$out/logs/sheets.log" 2>&1 &&
       "$bin/render-motion" --out "$f/sheet-$name.png" --contact-sheet 6 --size 640x360 --title "truth,$name" \
         "${wav%.*}.bvh" "$out/predicted/$name/$stem.bvh" >> "$out/logs/sheets.log" 2>&1; then
      sheets+=("$name")
    else
      echo "reproduce-paper.sh: contact sheet of $name failed; see $out/logs/sheets.log" >&2
    fi
  done
else
  echo "== contact sheets skipped (no WAV + BVH take in $corpus, or predict / render-motion not built)"
fi

labels=$(IFS=,; echo "${names[*]}")
table="$("$bin/evaluate" --summary "${reports[@]}" --names "$labels")"
{
  echo "# Paper experiment grid ($scale scale)"
  echo
  echo "Corpus: \`$corpus\`; configs: \`${configs#$root/}\`; evaluation on $windows fixed windows (seed $seed) of the"
  echo "validation takes and on the whole validation takes. Generated by tools/reproduce-paper.sh"
  echo "in $SECONDS s. Definitions: docs/evaluation.md. Cells \"a / b / c\" are model / zero-velocity"
  echo "baseline / mean-pose baseline; whole-take cells are prediction / truth."
  echo
  echo "$table"
  echo
  echo "Per-model reports: eval/<name>.md."
  echo
  echo "## Figures"
  echo
  echo "![Figure 2](figures/fig2-pretraining.png)"
  echo
  echo "![Figure 3](figures/fig3-speech-pretrained.png)"
  echo
  echo "![Figure 4](figures/fig4-frozen-and-scratch.png)"
  echo
  echo "![Pretrained vs not](figures/fig-pretrained-vs-scratch.png)"
  echo
  echo "![Figure 5](figures/fig5-angles.png)"
  if [[ ${#sheets[@]} -gt 0 ]]; then
    echo
    echo "## Contact sheets: take $stem, truth | prediction"
    for name in "${sheets[@]}"; do
      echo
      echo "![$name](figures/sheet-$name.png)"
    done
  fi
} > "$out/summary.md"
echo "reproduce-paper.sh: report in $out/summary.md ($SECONDS s)"
