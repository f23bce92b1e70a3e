#!/usr/bin/env bash
# The real-data development corpus (docs/realism.md): the two whole ZEGGS takes of
# REALDATA/pairs (9 upper-body joints as global positions + x, y, z, w quaternions at 60 fps, with
# their 16 kHz speech; MANIFEST.md) imported to BVH with gesture-data pose2bvh and cut into paired
# takes of 10-20 s with gesture-data cut, the last two held out:
#
#   tools/make-real-corpus.sh REALDATA OUT [BIN_DIR]
#
# REALDATA: the folder of MANIFEST.md (../shared/realdata beside a clone); OUT: the corpus folder
# (made anew); BIN_DIR: the built executables (default build/bin).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
[ $# -ge 2 ] || { echo "usage: tools/make-real-corpus.sh REALDATA OUT [BIN_DIR]" >&2; exit 1; }
pairs=$1/pairs
out=$2
bin=${3:-$root/build/bin}
[ -d "$pairs" ] || { echo "make-real-corpus: no folder '$pairs'" >&2; exit 1; }
if [ ! -x "$bin/gesture-data" ] && [ $# -lt 3 ]; then
  # A fresh clone: set up and build the one executable this needs (as tools/demo.sh does its own).
  bash "$root/tools/setup.sh"
  cmake -S "$root" -B "$root/build" -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$root/build" -j"$(nproc)" --target gesture-data
fi
# The layout MANIFEST.md documents: hips, spine, chest, then each arm from the chest; metres.
pose=(--parents 0,0,1,2,3,4,2,6,7 --fps 60 --position-scale 100
      --names hips,spine,chest,right_upper_arm,right_forearm,right_hand,left_upper_arm,left_forearm,left_hand)
rm -rf "$out"
mkdir -p "$out/bvh"
for stem in 001_Neutral_0_x_1_0 003_Neutral_2_x_1_0; do
  "$bin/gesture-data" pose2bvh "$pairs/$stem.npy" "$out/bvh/$stem.bvh" "${pose[@]}"
  "$bin/gesture-data" cut "$pairs/$stem.wav" "$out/bvh/$stem.bvh" "$out" --min-seconds 10 --max-seconds 20 \
    --validation 2
done
rm -rf "$out/bvh"
