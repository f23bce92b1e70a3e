#!/usr/bin/env bash
# Optional check that Blender's BVH importer reads predicted BVH files: bone names, frame count,
# frame rate and keyframes must match each file's header (tools/check_blender_import.py).
# Needs Debian's `blender` package (large, so neither tools/setup.sh nor CI installs it):
#   apt-get install -y --no-install-recommends blender
# Usage: tools/check-blender.sh FILE.bvh...   (exit 0 when every file imports correctly)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
blender=${BLENDER:-blender}
if ! command -v "$blender" >/dev/null 2>&1; then
  echo "check-blender: '$blender' not found (apt-get install -y --no-install-recommends blender)" >&2
  exit 1
fi
if [ $# -eq 0 ]; then
  echo "usage: tools/check-blender.sh FILE.bvh..." >&2
  exit 1
fi
status=0
for file in "$@"; do
  log=$(mktemp)
  if "$blender" -b --factory-startup --python-exit-code 1 \
       --python "$root/tools/check_blender_import.py" -- "$file" >"$log" 2>&1; then
    grep '^blender import:' "$log" || true
  else
    echo "check-blender: $file FAILED:" >&2
    grep -v '^\s*$' "$log" | tail -n 20 >&2
    status=1
  fi
  rm -f "$log"
done
exit $status
