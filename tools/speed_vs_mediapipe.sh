#!/usr/bin/env bash
# The shipped MCAP graph against MediaPipe Hands' own Python pipeline, one after the other on the
# same frames and machine: sharpy reads them from an MCAP recording (decoding included, with all
# of track_mcap.ron's sinks), MediaPipe from memory (decoding excluded).
#   tools/speed_vs_mediapipe.sh RECORDING.mcap DIR/rgb/*.png
# RECORDING.mcap holds the frames of DIR (e.g. written by a folder → mcap_writer graph). Needs a
# release build (cargo build --release) and MediaPipe 0.10.14 for the python3 on the PATH
# (pip install mediapipe==0.10.14).
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 2 ] || { echo "usage: $0 RECORDING.mcap FRAME.png..." >&2; exit 2; }
mcap=$1
shift
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
echo "== sharpy: examples/track_mcap.ron on $mcap"
target/release/sharpy run examples/track_mcap.ron --set source.path="$mcap" --out "$out" 2>&1 \
    | grep -E "frames in|^(source|mediapipe|network|refine|overlay|mcap|quality) "
echo "== MediaPipe Hands (Python, video mode) on the same $# frames"
python3 tools/mediapipe_speed.py "$@"
