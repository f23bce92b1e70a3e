#!/usr/bin/env bash
# Installs every Debian package that building, testing and running gesturegru needs, with apt-get
# (as root, or through sudo), and the npm package of test-onnx into the source tree's .node/.
# Does nothing when all are present.
set -euo pipefail

packages=(
  g++ make cmake git pkg-config        # toolchain: a fresh Debian 12 has none of it
  libeigen3-dev                        # the GRU library's matrix products
  libsndfile1-dev                      # WAV/FLAC/OGG/AIFF reading
  libfftw3-dev                         # log-mel spectra (single precision, fftw3f)
  libgtest-dev                         # unit tests
  libcli11-dev                         # command lines
  nlohmann-json3-dev                   # configs, checkpoint headers, logs
  gnuplot-nox                          # loss-curve and joint-angle plots (PNG)
  alsa-utils                           # tests: real recorded speech WAVs in /usr/share/sounds/alsa
  espeak-ng                            # tests: real WAV streams with placeholder sizes (espeak-ng --stdout; test-audio, test-predict)
  libcairo2-dev                        # render-motion: antialiased stick figures and text
  libavcodec-dev libavformat-dev       # render-motion: H.264 (libx264) / AAC / GIF encoding, MP4 muxing
  libswresample-dev libavutil-dev      # render-motion: sound resampled for the AAC encoder
  ffmpeg                               # tests: ffprobe checks the rendered MP4s
  libopenmpi-dev openmpi-bin           # data-parallel training and sharded prediction under mpirun (docs/cluster.md)
  python3-onnx                         # tests: ONNX's checker on export-model's files (test-onnx, docs/export.md)
  python3-dev pybind11-dev python3-numpy  # the Python module gesturegru (docs/python.md)
  python3-pytest                       # tests/python
  python3-setuptools python3-wheel python3-venv  # pip install --no-build-isolation ./python, offline
)
# tests: ONNX Runtime runs exported models under Node.js (test-onnx); Debian's nodejs and npm unless
# a node and npm are on the PATH already (a Node.js of another origin brings its own npm).
command -v node >/dev/null 2>&1 || packages+=(nodejs)
command -v npm >/dev/null 2>&1 || packages+=(npm)
# Optional: python3-matplotlib for the plot of docs/python.md's example; python3-scipy (and
# torchaudio, not a Debian package) only to regenerate committed fixtures (tests/fixtures/*/make_*.py):
# GESTUREGRU_SETUP_EXTRA="python3-matplotlib python3-scipy" tools/setup.sh
if [ "${GESTUREGRU_SETUP_EXTRA:-}" != "" ]; then
  # shellcheck disable=SC2206
  packages+=(${GESTUREGRU_SETUP_EXTRA})
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

# onnxruntime-node (its CPU library is inside the package; --ignore-scripts: its install script
# would download more) into the git-ignored .node/ of the source tree, where test-onnx looks.
install_onnxruntime() {
  local root version=1.30.0
  root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
  if grep -q "\"version\": \"$version\"" "$root/.node/node_modules/onnxruntime-node/package.json" 2>/dev/null; then
    return 0
  fi
  echo "setup: installing onnxruntime-node $version into $root/.node" >&2
  if ! npm install --ignore-scripts --no-audit --no-fund --prefix "$root/.node" "onnxruntime-node@$version" >/dev/null; then
    echo "setup: 'npm install onnxruntime-node@$version' failed: is the npm registry reachable?" >&2
    exit 1
  fi
}

if [ ${#missing[@]} -eq 0 ]; then
  install_onnxruntime
  exit 0
fi

echo "setup: installing ${missing[*]}" >&2
if [ "$(id -u)" -eq 0 ]; then
  SUDO=()
elif command -v sudo >/dev/null 2>&1; then
  SUDO=(sudo)
else
  echo "setup: missing packages (${missing[*]}) and not root, and no sudo to install them" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
if ! "${SUDO[@]}" apt-get update -qq; then
  echo "setup: 'apt-get update' failed: is a Debian package mirror reachable?" >&2
  exit 1
fi
if ! "${SUDO[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null; then
  echo "setup: 'apt-get install ${missing[*]}' failed" >&2
  exit 1
fi
install_onnxruntime
