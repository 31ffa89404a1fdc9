#!/bin/sh
# `--tract-bin` for check_onnx.py: runs MODEL on INPUT.npy (and, for an RGB-D model, DEPTH.npy)
# through the `network` node's own tract loader (detection/tests/learned_tract_dump.rs) and writes
# OUT_DIR/logits.npy and correspondence.npy.
#   training/tract_run.sh MODEL.onnx INPUT.npy OUT_DIR [DEPTH.npy]
set -eu
[ $# -eq 3 ] || [ $# -eq 4 ] || { echo "usage: $0 MODEL.onnx INPUT.npy OUT_DIR [DEPTH.npy]" >&2; exit 2; }
spec="$(realpath "$1");$(realpath "$2");$(realpath "$3")"
[ $# -eq 4 ] && spec="$spec;$(realpath "$4")"
cd "$(dirname "$0")/.."
SHARPY_TRACT_DUMP="$spec" cargo test --release --quiet -p sharpy-detection --test learned_tract_dump \
    -- --ignored --exact dump_outputs >/dev/null
