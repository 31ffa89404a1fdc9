#!/usr/bin/env bash
# Reproduces the dense detector: build sharpy, venv, data, train, export, check, evaluate.
# Usage: training/reproduce.sh   (env: MINUTES=95 VENV=/tmp/venv-train WORK=/tmp TARGET=/tmp/target-train)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
MINUTES="${MINUTES:-95}"
VENV="${VENV:-/tmp/venv-train}"
WORK="${WORK:-/tmp}"
TARGET="${TARGET:-/tmp/target-train}"

(cd "$here/.." && CARGO_TARGET_DIR="$TARGET" cargo build --release --bin sharpy)
sharpy="$TARGET/release/sharpy"
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/pip" install -q -r "$here/requirements.txt"
py="$VENV/bin/python"

[ -f "$WORK/sharpy-train/manifest.json" ] || "$sharpy" synth export --sequence random --randomize \
  --frames 2000 --seed 1 --width 320 --height 240 --out "$WORK/sharpy-train"
[ -f "$WORK/sharpy-train2/manifest.json" ] || "$sharpy" synth export --sequence random --randomize \
  --frames 4000 --seed 2 --width 320 --height 240 --out "$WORK/sharpy-train2"
[ -f "$WORK/sharpy-eval/manifest.json" ] || "$sharpy" synth export --sequence random --randomize \
  --frames 200 --seed 999 --width 320 --height 240 --out "$WORK/sharpy-eval"

cd "$here"
nice -n 5 "$py" train.py --data "$WORK/sharpy-train" "$WORK/sharpy-train2" --out "$WORK/sharpy-run" --minutes "$MINUTES" --seed 0
"$py" export.py --checkpoint "$WORK/sharpy-run/last.pt" --out "$WORK/sharpy-run/detector_dense.onnx"
"$py" check_onnx.py --onnx "$WORK/sharpy-run/detector_dense.onnx" --checkpoint "$WORK/sharpy-run/last.pt" \
  --tract-bin "$here/tract_run.sh"
"$py" evaluate.py --onnx "$WORK/sharpy-run/detector_dense.onnx" --data "$WORK/sharpy-eval" \
  --json "$WORK/sharpy-run/eval.json"
echo "copy $WORK/sharpy-run/detector_dense.onnx to models/ only if meets_targets is true above"
