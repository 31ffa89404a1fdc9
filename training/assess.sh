#!/usr/bin/env bash
# Assesses a training state: exports its EMA weights to OUT/detector.onnx, checks the contract,
# PyTorch vs onnxruntime and the node's tract loader vs onnxruntime (≤ 1e-4), the per-pixel
# held-out figures (evaluate.py, full frame and tracking crop, third-person and egocentric, and per
# visible share on hand-hand occlusion), and the learned pipeline on the
# tour (examples/track_learned.ron with this model; seeds 0, 7001, 7002), on the two-hand
# `crossing` sequence and on the `mismatched` hand (the gates of tests/learned_gates.rs),
# writing each step's output under OUT.
# Usage: training/assess.sh STATE_DIR OUT_DIR   (e.g. training/assess.sh training/state/rgbd target/assess-rgbd)
#   env: WEIGHTS=ema (the moving average, the default) or model (the last raw weights; after a
#   cooldown they may be the better ones), VENV, WORK
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
[ $# -eq 2 ] || { echo "usage: $0 STATE_DIR OUT_DIR" >&2; exit 2; }
state="$(realpath "$1")"
mkdir -p "$2"
out="$(realpath "$2")"
VENV="${VENV:-$here/../target/venv-train}"
WORK="${WORK:-$here/../target/training-work}"
py="$VENV/bin/python"
cd "$here"
"$py" export.py --checkpoint "$state/last.pt" --weights "${WEIGHTS:-ema}" --out "$out/detector.onnx"
"$py" check_onnx.py --onnx "$out/detector.onnx" --checkpoint "$state/last.pt" --weights "${WEIGHTS:-ema}" --tract-bin "$here/tract_run.sh" | tee "$out/check_onnx.txt"
"$py" evaluate.py --onnx "$out/detector.onnx" --data "$WORK/sharpy-eval" --json "$out/eval.json"
"$py" evaluate.py --onnx "$out/detector.onnx" --data "$WORK/sharpy-eval-ego" --json "$out/eval_ego.json"
"$py" evaluate.py --onnx "$out/detector.onnx" --data "$WORK/sharpy-eval-occlusion" --by-visibility \
  --json "$out/eval_occlusion.json"
cd "$here/.."
cargo build --release --quiet --bin sharpy
run() {  # name, then --set values
  local name="$1"; shift
  local sets=()
  for s in "$@"; do sets+=(--set "$s"); done
  ./target/release/sharpy run examples/track_learned.ron --quiet --out "$out/$name" \
    --set "network.model=$out/detector.onnx" --set overlay.every=1000000 "${sets[@]}" > "$out/$name.txt"
  echo "== $name"; grep -A5 "^accuracy over" "$out/$name.txt" || tail -n 20 "$out/$name.txt"
}
for seed in 0 7001 7002; do run "tour$seed" "source.seed=$seed"; done
run crossing source.sequence=crossing source.side=both
run mismatched source.model=mismatched
