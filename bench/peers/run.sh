#!/usr/bin/env bash
# Side-by-side: roadwatch against OpenCV's MOG2 and KNN (opencv-python-headless from PyPI) on the same
# CDnet highway frames, in the same run. Prints both F-measures, both frame rates and their ratio.
# Usage: bench/peers/run.sh [SEQUENCE_DIR]   (default ../shared/data/cdnet/highway)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
seq="${1:-$repo/../shared/data/cdnet/highway}"
venv="$repo/target/peers-venv"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check opencv-python-headless numpy
fi
(cd "$repo" && cargo build -q --release -p roadwatch-cli)
"$venv/bin/python" "$here/peers.py" --sequence "$seq" --roadwatch "$repo/target/release/roadwatch"
