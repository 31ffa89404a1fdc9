#!/usr/bin/env bash
# Shows whether a change of the code left the results alone: runs every example graph, scores each
# JSONL results file it writes with `sharpy eval --json`, and compares the figures with
# examples/results_metrics.json within the tolerances tools/results_metrics.py states. A graph that
# cannot run here (it reads a recording, or a model this build does not ship) is listed as skipped
# with its error; if it ran when the figures were recorded, its files show up as missing.
#   tools/results_metrics.sh           # compare; exit status 1 and the differing figures on a change
#   tools/results_metrics.sh --write   # record the current figures (after an intended change)
# Outputs in out/digest/ (each results file beside its FILE.metrics.json). Figures that change on
# purpose (a new model, a fixed bug) are rewritten with --write in the same commit, and the commit
# message says why.
set -euo pipefail
cd "$(dirname "$0")/.."
write=false
[ "${1:-}" = "--write" ] && write=true
cargo build --release --quiet --bin sharpy
bin="${CARGO_TARGET_DIR:-target}/release/sharpy"
for graph in examples/*.ron; do
    name="$(basename "$graph" .ron)"
    out="out/digest/$name"
    rm -rf "$out"
    mkdir -p out/digest
    # The two halves of the remote pipeline run together: the tracker listens, the camera sends.
    [ "$name" = remote_camera ] && continue
    if [ "$name" = remote_tracker ]; then
        "$bin" run examples/remote_camera.ron --quiet --out out/digest/remote_camera \
            >out/digest/remote_camera.log 2>&1 &
    fi
    if ! "$bin" run "$graph" --quiet --out "$out" >"$out.log" 2>&1; then
        echo "skipped $name: $(grep -m1 -i error "$out.log" || tail -n1 "$out.log")" >&2
        continue
    fi
    for results in $(find "$out" -name '*.jsonl' | sort); do
        "$bin" eval "$results" --json "${results%.jsonl}.metrics.json" >/dev/null 2>&1 ||
            echo "no figures for $results (no ground truth?)" >&2
    done
    wait
done
if $write; then
    python3 tools/results_metrics.py write out/digest examples/results_metrics.json
else
    python3 tools/results_metrics.py compare out/digest examples/results_metrics.json
fi
