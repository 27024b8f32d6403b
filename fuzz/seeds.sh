#!/usr/bin/env bash
# Writes a small seed corpus for the `mp4` target into fuzz/corpus/mp4 (not committed): valid
# H.264 MP4s of a few frames (baseline and High with B-frames, moov last and first), so that the
# fuzzer starts past the header parser and reaches the sample table and the decoder.
# Needs ffmpeg (with libx264, as Debian's). Usage: fuzz/seeds.sh [SHARED_DATA_DIR]
set -euo pipefail
cd "$(dirname "$0")"
out=corpus/mp4
mkdir -p "$out"
ff() { ffmpeg -loglevel error -y "$@"; }
ff -f lavfi -i testsrc=size=64x48:rate=10 -frames:v 6 -c:v libx264 -profile:v baseline -pix_fmt yuv420p "$out/seed_baseline.mp4"
ff -f lavfi -i testsrc=size=96x64:rate=25 -frames:v 8 -c:v libx264 -profile:v high -bf 2 -pix_fmt yuv420p "$out/seed_high_bframes.mp4"
ff -i "$out/seed_baseline.mp4" -c copy -movflags +faststart "$out/seed_faststart.mp4"
# Three frames of the real highway clip, when ../shared/data is there.
data="${1:-../../shared/data}"
if [ -f "$data/video/highway_baseline.mp4" ]; then
  ff -i "$data/video/highway_baseline.mp4" -frames:v 3 -c copy "$out/seed_highway_3frames.mp4"
fi
ls -l "$out"
