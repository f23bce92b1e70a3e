#!/usr/bin/env bash
# True and predicted joint angles over one window as a PNG (gnuplot), like the paper's Figure 5:
# solid lines are the recorded motion over the whole window, dashed lines the model's prediction,
# which starts at the frame marked by the vertical line (frame 180 of a 200-frame speech window).
#
# Usage: tools/plot_angles.sh WINDOW.tsv OUT.png [TITLE]
#   WINDOW.tsv  written by `evaluate --dump-window WINDOW.tsv` (columns: frame, seconds, then
#               "<joint>:<axis>rotation true" and "... predicted" per channel, degrees; NaN where
#               there is no prediction; a '#' header line naming the prediction's first frame)
set -euo pipefail

if [[ $# -lt 2 || "$1" == -h || "$1" == --help ]]; then sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; exit 1; fi
tsv="$1"; out="$2"; title="${3:-}"
[[ -f "$tsv" ]] || { echo "plot_angles.sh: '$tsv' not found" >&2; exit 2; }
command -v gnuplot >/dev/null || { echo "plot_angles.sh: gnuplot not found (tools/setup.sh installs gnuplot-nox)" >&2; exit 1; }

start=$(sed -n '1s/.*prediction starts at frame \([0-9]*\).*/\1/p' "$tsv")
[[ -n "$start" ]] || { echo "plot_angles.sh: '$tsv' has no '# ... prediction starts at frame N' line" >&2; exit 2; }
cols=$(awk -F'\t' '!/^#/ { print NF; exit }' "$tsv")
channels=$(( (cols - 2) / 2 ))
[[ $channels -ge 1 ]] || { echo "plot_angles.sh: '$tsv' has no angle columns" >&2; exit 2; }
[[ -n "$title" ]] || title="$(sed -n '1s/^# //p' "$tsv" | sed 's/; angles in degrees//')"

gnuplot <<EOF
set terminal pngcairo size 900,500 font 'Sans,10'
set output '$out'
set datafile separator "\t"
set datafile missing "NaN"
set title '${title//\'/}' noenhanced
set xlabel 'frame of the window'
set ylabel 'joint angle (degrees)'
set grid
set key outside right top noenhanced
set arrow from $start, graph 0 to $start, graph 1 nohead dt 3 lw 1.5 lc rgb 'gray30'
set label 'prediction starts (frame $start)' at $start, graph 0.97 right offset -0.5,0 tc rgb 'gray30'
plot for [c=0:$((channels - 1))] '$tsv' using 1:(column(3 + 2*c)) with lines lw 1.5 lc (c + 1) title columnhead(3 + 2*c), \
     for [c=0:$((channels - 1))] '$tsv' using 1:(column(4 + 2*c)) with lines lw 2.5 dt 2 lc (c + 1) title columnhead(4 + 2*c)
EOF
echo "plot_angles.sh: wrote $out"
