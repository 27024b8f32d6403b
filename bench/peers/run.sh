#!/usr/bin/env bash
# Side-by-side: roadwatch against OpenCV's MOG2 and KNN (opencv-python-headless from PyPI) and BGSLibrary's
# SuBSENSE and selective running average (AdaptiveSelectiveBackgroundLearning, through its Python module
# pybgs, built from the PyPI sdist against Debian's OpenCV) on the same CDnet highway frames, in the same
# run. Prints each F-measure, each frame rate and roadwatch's ratios.
#
# Usage: bench/peers/run.sh [SEQUENCE_DIR] [--peers mog2,knn,subsense,asbl] [--rounds N]
#   SEQUENCE_DIR  default ../shared/data/cdnet/highway (beside the checkout)
#   --peers       which peers run beside roadwatch (default all four); without subsense and asbl,
#                 pybgs is neither built nor imported
#   --rounds      rounds of every peer then roadwatch (default 3): each round's ratios are printed, the
#                 table shows median fps, the ratio lines the median of the rounds' ratios
# Environment:
#   PYBGS_JOBS=N     parallel compile jobs for pybgs (default 2; the build runs under nice -n 19)
#   PYBGS_RETRY=1    try the pybgs build again after a failed one (otherwise a failure is remembered
#                    in target/pybgs-build/FAILED and the BGSLibrary peers are skipped)
#   ROADWATCH=PATH   use this roadwatch binary instead of building it with cargo (release)
#
# Everything installed or built stays under target/ (gitignored): target/peers-venv (Python packages,
# pybgs included), target/pybgs-build (the sdist, its build tree and build.log).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"

seq=""
peers="mog2,knn,subsense,asbl"
rounds=3
while [ $# -gt 0 ]; do
  case "$1" in
    --peers) peers="${2:?--peers needs a list}"; shift 2 ;;
    --peers=*) peers="${1#--peers=}"; shift ;;
    --rounds) rounds="${2:?--rounds needs a number}"; shift 2 ;;
    --rounds=*) rounds="${1#--rounds=}"; shift ;;
    -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
    -*) echo "run.sh: unknown option $1" >&2; exit 2 ;;
    *) seq="$1"; shift ;;
  esac
done
seq="${seq:-$repo/../shared/data/cdnet/highway}"

venv="$repo/target/peers-venv"
py="$venv/bin/python"
pipq=("$venv/bin/pip" install -q --disable-pip-version-check)
if [ ! -x "$py" ] || ! "$py" -c "import cv2, numpy" 2>/dev/null; then
  python3 -m venv "$venv"
  "${pipq[@]}" opencv-python-headless numpy
fi

# --- pybgs (BGSLibrary), only when a BGSLibrary peer is asked for -----------------------------------
want_pybgs=0
case ",$peers," in *,subsense,*|*,asbl,*) want_pybgs=1 ;; esac

build_pybgs() {
  local bdir="$repo/target/pybgs-build" jobs="${PYBGS_JOBS:-2}"
  mkdir -p "$bdir"
  if [ -e "$bdir/FAILED" ] && [ "${PYBGS_RETRY:-0}" != 1 ]; then
    echo "pybgs: an earlier build failed ($(cat "$bdir/FAILED")); PYBGS_RETRY=1 tries again." >&2
    return 1
  fi
  rm -f "$bdir/FAILED"
  # System packages: cmake and OpenCV's C++ headers and libraries (pybgs links to them), a C++ compiler.
  local missing=()
  command -v cmake >/dev/null || missing+=(cmake)
  [ -e /usr/include/opencv4/opencv2/opencv.hpp ] || missing+=(libopencv-dev)
  command -v g++ >/dev/null || missing+=(g++)
  command -v make >/dev/null || missing+=(make)
  if [ ${#missing[@]} -gt 0 ]; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
      echo "pybgs: installing ${missing[*]} with apt-get" >&2
      { apt-get update -q && DEBIAN_FRONTEND=noninteractive nice -n 19 apt-get install -y -q \
          --no-install-recommends "${missing[@]}"; } >"$bdir/apt.log" 2>&1 \
        || { echo "apt-get install ${missing[*]} failed (see $bdir/apt.log)" >"$bdir/FAILED"; return 1; }
    else
      echo "missing ${missing[*]} and not root with apt-get" >"$bdir/FAILED"
      return 1
    fi
  fi
  # setuptools and wheel: the build runs without isolation, against the venv's numpy.
  "${pipq[@]}" setuptools wheel >"$bdir/build.log" 2>&1 \
    || { echo "pip install setuptools wheel failed (see $bdir/build.log)" >"$bdir/FAILED"; return 1; }
  local t0=$SECONDS
  echo "pybgs: building from the PyPI sdist (nice -n 19, $jobs jobs; a few minutes), log in $bdir/build.log" >&2
  # setup.py hard-codes `cmake --build ... -- -j8`, which overrides MAKEFLAGS: sed puts $jobs there.
  # (&& chains: set -e does not act inside a function called as a condition.)
  (
    cd "$bdir" && rm -rf pybgs-3.3.1 \
      && { [ -e pybgs-3.3.1.tar.gz ] || "$venv/bin/pip" download -q --disable-pip-version-check --no-deps \
             --no-build-isolation -d . "pybgs==3.3.1"; } \
      && tar xzf pybgs-3.3.1.tar.gz \
      && sed -i "s/\"-j8\"/\"-j$jobs\"/" pybgs-3.3.1/setup.py \
      && MAKEFLAGS="-j$jobs" CMAKE_BUILD_PARALLEL_LEVEL="$jobs" nice -n 19 "$venv/bin/pip" install -v \
           --disable-pip-version-check --no-build-isolation ./pybgs-3.3.1
  ) >>"$bdir/build.log" 2>&1 \
    || { echo "build failed after $((SECONDS - t0)) s (see $bdir/build.log)" >"$bdir/FAILED"; return 1; }
  echo "pybgs: built and installed in $((SECONDS - t0)) s" >&2
}

if [ "$want_pybgs" = 1 ] && ! (cd /tmp && "$py" -c "import pybgs" >/dev/null 2>&1); then
  if ! build_pybgs; then
    echo "pybgs: not available ($(cat "$repo/target/pybgs-build/FAILED" 2>/dev/null || echo unknown));" \
      "SuBSENSE and the selective running average are skipped, the other peers run." >&2
  fi
fi

# --- roadwatch ---------------------------------------------------------------------------------------
if [ -n "${ROADWATCH:-}" ]; then
  rw_bin="$ROADWATCH"
else
  (cd "$repo" && cargo build -q --release -p roadwatch-cli)
  target_dir="$(cd "$repo" && cargo metadata -q --format-version 1 --no-deps \
    | "$py" -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')"
  rw_bin="$target_dir/release/roadwatch"
fi
"$py" "$here/peers.py" --sequence "$seq" --roadwatch "$rw_bin" --peers "$peers" --rounds "$rounds"
