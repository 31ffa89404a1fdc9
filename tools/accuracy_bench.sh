#!/usr/bin/env bash
# The accuracy benchmark: runs the tracking graphs of examples/ (fixed seeds, 300 frames
# of the synthetic `tour` at 640×480) and prints each one's metrics table, recomputed from its
# results file with `sharpy eval` (the same numbers as the run's own table and metrics.json).
#   tools/accuracy_bench.sh [GRAPH_NAME...]     # default: all track_*.ron; outputs in out/bench/
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet --bin sharpy
bin="${CARGO_TARGET_DIR:-target}/release/sharpy"
names=("$@")
if [ ${#names[@]} -eq 0 ]; then
    names=(track_synthetic track_corrupted track_unconstrained track_no_e2d track_adam track_no_temporal
           track_smooth track_smooth_unconstrained)
fi
for name in "${names[@]}"; do
    out="out/bench/$name"
    "$bin" run "examples/$name.ron" --quiet --out "$out" --set overlay.every=1000000 >"$out.log" 2>&1 \
        || { echo "$name: run failed, see $out.log"; tail -5 "$out.log"; continue; }
    echo "== $name ($(grep -Eo '[0-9]+ frames in [0-9.]+ s' "$out.log" || true))"
    "$bin" eval "$out/results.jsonl"
    grep -E '^refine ' "$out.log" | awk '{print "refine mean " $3 " ms, p95 " $5 " ms per frame"}' || true
done
