#!/usr/bin/env bash
# The live-run soak of issue 11: a 30-minute live run against a local MJPEG-over-HTTP stream that
# is killed and restarted three times, compared with the same frames processed as a file.
#
#   bench/live_soak.sh [WORKDIR]          (default /tmp/roadwatch-soak; needs ffmpeg, sqlite3)
#
# Environment: ROADWATCH (binary, default target/release/roadwatch, copied into WORKDIR so that a
# rebuild does not touch the running one), FRAMES (a folder of in%06d.jpg, default the CDnet
# highway frames in ../shared/data), LOOPS (default 32: 32 x 1700 frames = 54,400 frames, 30.2 min
# at 30 fps), PORT (default 18555), KILLS_AT (seconds into the run, default "300 800 1300"),
# DOWN_S (how long the server stays down after each kill, default "5 20 45"), CONFIG.
#
# The stream is the frames in order (symlinks WORKDIR/frames/f%06d.jpg, looped), served by
# `ffmpeg -re ... -c copy -f mpjpeg -listen 1`. The first kill is a SIGKILL, the second a SIGSTOP
# (the stream stalls: roadwatch notices after live.stall_timeout_s and reconnects) followed by a
# SIGKILL, the third a SIGKILL. After each, the server is started again at the frame roadwatch
# reports it lost the stream after (its warning "stream lost after frame K"), so that every frame
# is received exactly once, in order: the live counts must equal the file run's. The file run reads
# the same JPEG bytes (an MJPEG Matroska file, concatenated LOOPS times with ffmpeg's concat
# demuxer) through the same ffmpeg decoder. When the last frame has been served, the stream
# ends (a fourth, open gap) and the run is stopped with SIGINT (exit 130, everything committed).
#
# Prints the counts of both runs, every gap, and the live run's RSS at 1, 10 and 30 minutes
# (sampled every 10 s into WORKDIR/rss.log).
set -euo pipefail

here=$(cd "$(dirname "$0")/.." && pwd)
work=${1:-/tmp/roadwatch-soak}
bin_src=${ROADWATCH:-$here/target/release/roadwatch}
frames_src=${FRAMES:-$here/../shared/data/cdnet/highway/input}
loops=${LOOPS:-32}
port=${PORT:-18555}
read -r -a kills_at <<<"${KILLS_AT:-300 800 1300}"
read -r -a down_s <<<"${DOWN_S:-5 20 45}"
config=${CONFIG:-$here/configs/highway.toml}

for p in ffmpeg sqlite3; do
    command -v "$p" >/dev/null || { echo "live_soak: needs $p" >&2; exit 2; }
done
[ -d "$frames_src" ] || { echo "live_soak: no frames at $frames_src" >&2; exit 2; }

rm -rf "$work"
mkdir -p "$work/frames"
cp "$bin_src" "$work/roadwatch"
bin=$work/roadwatch
mapfile -t jpgs < <(ls "$frames_src" | grep -E '^in[0-9]{6}\.jpg$' | sort)
per=${#jpgs[@]}
total=$((per * loops))
echo "live_soak: $per frames x $loops loops = $total frames ($(awk "BEGIN{printf \"%.1f\", $total/30/60}") min at 30 fps)"
i=0
for ((l = 0; l < loops; l++)); do
    for j in "${jpgs[@]}"; do
        ln -s "$frames_src/$j" "$(printf '%s/frames/f%06d.jpg' "$work" "$i")"
        i=$((i + 1))
    done
done
ffmpeg -nostdin -hide_banner -loglevel error -framerate 30 -i "$frames_src/in%06d.jpg" -c copy \
    "$work/clip.mkv"
: >"$work/soak.ffconcat"
echo "ffconcat version 1.0" >>"$work/soak.ffconcat"
for ((l = 0; l < loops; l++)); do echo "file clip.mkv" >>"$work/soak.ffconcat"; done

listening() { grep -q ":$(printf '%04X' "$port") 00000000:0000 0A" /proc/net/tcp; }

server_pid=
serve_from() { # frame index to start at
    ffmpeg -nostdin -hide_banner -loglevel error -re -framerate 30 -start_number "$1" \
        -i "$work/frames/f%06d.jpg" -frames:v $((total - $1)) -c copy -f mpjpeg -flush_packets 1 \
        -listen 1 "http://127.0.0.1:$port/" 2>>"$work/server.err" &
    server_pid=$!
    for _ in $(seq 1 100); do listening && return 0; sleep 0.1; done
    echo "live_soak: server did not listen" >&2
    return 1
}

# Waits for roadwatch's n-th "stream lost after frame K" warning; prints K.
lost_frame() {
    local n=$1
    while :; do
        local k
        k=$(grep -o 'stream lost after frame [0-9]*' "$work/live.err" 2>/dev/null | sed -n "${n}p" |
            grep -o '[0-9]*$' || true)
        [ -n "$k" ] && { echo "$k"; return; }
        kill -0 "$live_pid" 2>/dev/null || { echo "live_soak: roadwatch ended early" >&2; exit 1; }
        sleep 0.2
    done
}

# Waits for roadwatch's n-th "stream back" message (the restarted server is being read).
wait_back() {
    while (($(grep -c 'stream back at frame' "$work/live.err" 2>/dev/null || true) < $1)); do
        kill -0 "$live_pid" 2>/dev/null || { echo "live_soak: roadwatch ended early" >&2; exit 1; }
        sleep 0.2
    done
}

echo "live_soak: file run"
nice "$bin" run "$work/soak.ffconcat" -c "$config" -o "$work/file" -q >"$work/file.log" 2>&1 &
file_pid=$!

serve_from 0
start=$(date +%s)
"$bin" run "http://127.0.0.1:$port/" -c "$config" -o "$work/live" >"$work/live.log" 2>"$work/live.err" &
live_pid=$!
(
    while kill -0 "$live_pid" 2>/dev/null; do
        rss=$(awk '/VmRSS/ {print $2}' "/proc/$live_pid/status" 2>/dev/null || true)
        [ -n "$rss" ] && echo "$(($(date +%s) - start)) $rss" >>"$work/rss.log"
        sleep 10
    done
) &

for n in 0 1 2; do
    while (($(date +%s) - start < kills_at[n])); do sleep 1; done
    if ((n == 1)); then
        kill -STOP "$server_pid"
        k=$(lost_frame $((n + 1)))
        kill -KILL "$server_pid"
    else
        kill -KILL "$server_pid"
        k=$(lost_frame $((n + 1)))
    fi
    wait "$server_pid" 2>/dev/null || true
    echo "live_soak: kill $((n + 1)) at $(($(date +%s) - start)) s: roadwatch lost the stream after frame $k; server down ${down_s[n]} s"
    sleep "${down_s[n]}"
    serve_from "$k"
    wait_back $((n + 1))
done
wait "$server_pid" 2>/dev/null || true
k=$(lost_frame 4)
echo "live_soak: stream served to its end ($k of $total frames received); stopping the run"
kill -INT "$live_pid"
rc=0
wait "$live_pid" || rc=$?
wait "$file_pid" || true
echo "live_soak: live run exit $rc after $(($(date +%s) - start)) s"

counts() { python3 -c "import json,sys; s=json.load(open(sys.argv[1])); print(s['frames'], [(c['line'], c['lane'], c['direction'], c['count']) for c in s['counts']])" "$1"; }
echo "file run: frames, counts: $(counts "$work/file/summary.json")"
echo "live run: frames, counts: $(counts "$work/live/summary.json")"
python3 -c "import json; print('live summary:', json.load(open('$work/live/summary.json')).get('live'))"
sqlite3 -header -column "$work/live/roadwatch.db" \
    "SELECT start_frame, start_utc, end_utc, attempts, round(duration_s, 1) AS s, reason FROM gaps ORDER BY start_frame"
for t in 60 600 1800; do
    awk -v t=$t '$1 >= t { printf "RSS at %d s (sampled at %d s): %.1f MB\n", t, $1, $2 / 1024; exit }' "$work/rss.log"
done
awk 'END { printf "RSS at the end (%d s): %.1f MB\n", $1, $2 / 1024 }' "$work/rss.log"
if [ "$(counts "$work/file/summary.json")" = "$(counts "$work/live/summary.json")" ]; then
    echo "live_soak: counts EQUAL"
else
    echo "live_soak: counts DIFFER"
    exit 1
fi
