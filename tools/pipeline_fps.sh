#!/usr/bin/env bash
# Frames/s of the learned pipeline end to end from a recording at 640×480 on 2 threads: records
# the synthetic tour (one hand) and the crossing sequence (two hands) into MCAP with
# examples/synthetic_to_mcap.ron (ROS 2 raw images), runs tools/graphs/learned_from_mcap.ron on
# each, and prints frames/s with each node's mean and p95 from stats.json.
#   tools/pipeline_fps.sh [FRAMES]        # default 300; recordings and runs in out/fps/
# Wall-clock figures: run it on an otherwise idle machine and compare runs of the same session.
set -euo pipefail
cd "$(dirname "$0")/.."
frames="${1:-300}"
cargo build --release --quiet --bin sharpy
bin="${CARGO_TARGET_DIR:-target}/release/sharpy"
out=out/fps
mkdir -p "$out"
for case in "one_hand:source.sequence=tour:source.side=right" "two_hands:source.sequence=crossing:source.side=both"; do
    IFS=: read -r name seq side <<<"$case"
    rec="$out/$name-recording"
    "$bin" run examples/synthetic_to_mcap.ron --quiet --out "$rec" --set "src.frames=$frames" \
        --set "src.${seq#source.}" --set "src.${side#source.}" --set src.width=640 --set src.height=480 \
        --set overlay.every=1000000 >"$rec.log" 2>&1 || { echo "$name: recording failed, see $rec.log"; exit 1; }
    run="$out/$name"
    "$bin" run tools/graphs/learned_from_mcap.ron --quiet --out "$run" \
        --set "source.path=$PWD/$rec/recording.mcap" >"$run.log" 2>&1 || { echo "$name: run failed, see $run.log"; exit 1; }
    python3 - "$name" "$run/stats.json" <<'PY'
import json, sys
name, path = sys.argv[1], sys.argv[2]
s = json.load(open(path))
print(f"== {name}: {s['fps']:.1f} frames/s ({s['frames']} frames in {s['wall_s']:.2f} s on {s['threads']} threads)")
for n in s["nodes"]:
    print(f"   {n['node']:<12} mean {n['mean_ms']:7.3f} ms   p95 {n['p95_ms']:7.3f} ms")
PY
done
