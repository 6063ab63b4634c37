#!/usr/bin/env bash
# Latency and dropped frames of `guide` on a live stream, over loopback
# only (docs/results.md, "Live sources (issue 22)").
#
#   bash scripts/live_latency.sh [OUT_DIR]
#
# Renders the random-walk scenario at 720p and 1080p with `synth` (tuning
# seeds 555 and 556), re-encodes each as a 30 frames/s H.264 MPEG-TS with a
# key frame every second (looped once: 240 frames), then
#   1. streams it with `ffmpeg -re` to udp://127.0.0.1 and follows it with
#      `guide URL --out -` (2 workers): real time, as from an ROV;
#   2. pipes it with `cat` into `guide - --out -`: faster than the
#      analysis, to show the dropping.
# Each run's one-line summary (stderr) is kept as OUT_DIR/<res>-<mode>.json
# and a table is printed. Needs a release build and ffmpeg.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/live-latency}
bin=target/release/rovvision
mkdir -p "$out"
cargo build --release --quiet
printf '%-6s %-5s %8s %8s %8s %9s %9s %9s\n' res mode decoded analysed dropped median_ms p95_ms max_ms
for spec in 720:1280:720:555 1080:1920:1080:556; do
    IFS=: read -r res w h seed <<<"$spec"
    ts="$out/$res.ts"
    if [ ! -f "$ts" ]; then
        "$bin" synth --out "$out/synth-$res" --scenario random_walk --frames 120 \
            --seed "$seed" --width "$w" --height "$h" -q
        ffmpeg -v error -y -stream_loop 1 -i "$out/synth-$res/random_walk.mp4" -r 30 \
            -c:v libx264 -preset veryfast -g 30 -f mpegts "$ts"
    fi
    port=$((5800 + res / 10))
    (sleep 0.5; ffmpeg -v error -re -i "$ts" -c copy -f mpegts "udp://127.0.0.1:$port?pkt_size=1316") &
    "$bin" guide "udp://127.0.0.1:$port" --out - --stall-timeout 2 --threads 2 \
        2>"$out/$res-udp.err" >/dev/null
    wait
    cat "$ts" | "$bin" guide - --out - --threads 2 2>"$out/$res-pipe.err" >/dev/null
    for mode in udp pipe; do
        grep '^{' "$out/$res-$mode.err" >"$out/$res-$mode.json"
        python3 - "$out/$res-$mode.json" "$res" "$mode" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
l = d["latency"] or {}
print("%-6s %-5s %8d %8d %8d %9.1f %9.1f %9.1f" % (sys.argv[2], sys.argv[3],
      d["frames_decoded"], d["frames_analysed"], d["frames_dropped"],
      l.get("median_ms", 0), l.get("p95_ms", 0), l.get("max_ms", 0)))
PY
    done
done
