#!/usr/bin/env bash
# Makes what training needs and is not committed: the sharpy binary, the Python venv, the rendered
# freely licensed photographs scikit-image ships (tools/export_photos.py), the training data
# (seeds 1, 2, 3: 10,000 third-person frames; seed 4: 4000 egocentric frames; seed 5: 3000
# egocentric and seed 6: 3000 third-person frames textured with the photographs; seed 7: 4000
# third-person frames, every two-hand one with one hand partly in front of the other, textured
# with the photographs; seed 8: 4000 such frames with half the two-hand ones occluded and 30 % of
# the hands without a ball in a closing or closed fist; seed 9: 3000 such frames with 70 % of the
# hands turned by up to 180° instead of 80°, edge-on and the back to the camera; seed 10: 3000
# such frames with 30 % wide turns and half the hands that neither hold a ball nor make a fist
# bending their fingers back; all at 320x240)
# and the held-out sets (seed 999, 200 third-person frames; seed 998, 200 egocentric
# frames; seed 997, 300 third-person frames with hand-hand occlusion in every two-hand one, for
# evaluate.py --by-visibility), each only if missing, and their memory-mappable caches (dataset.py).
#   env: VENV=target/venv-train WORK=target/training-work TARGET=target (the repository's)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
VENV="${VENV:-$here/../target/venv-train}"
WORK="${WORK:-$here/../target/training-work}"
TARGET="${TARGET:-$here/../target}"

(cd "$here/.." && CARGO_TARGET_DIR="$TARGET" cargo build --release --quiet --bin sharpy)
sharpy="$TARGET/release/sharpy"
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/pip" install -q -r "$here/requirements.txt"

[ -f "$WORK/photos/LICENSES.txt" ] || "$VENV/bin/python" "$here/../tools/export_photos.py" "$WORK/photos"

render() {  # folder seed frames [view] [extra synth export arguments]
  [ -f "$WORK/$1/manifest.json" ] || "$sharpy" synth export --sequence random --randomize \
    --view "${4:-third_person}" --frames "$3" --seed "$2" --width 320 --height 240 --out "$WORK/$1" "${@:5}"
  (cd "$here" && "$VENV/bin/python" -c "import dataset, sys; dataset.load_export(sys.argv[1])" "$WORK/$1")
}
render sharpy-train 1 2000
render sharpy-train2 2 4000
render sharpy-train3 3 4000
render sharpy-train4 4 4000 egocentric
render sharpy-train5 5 3000 egocentric --photos "$WORK/photos"
render sharpy-train6 6 3000 third_person --photos "$WORK/photos"
render sharpy-train7 7 4000 third_person --photos "$WORK/photos" --occlusion 1
render sharpy-train8 8 4000 third_person --photos "$WORK/photos" --occlusion 0.5 --fists 0.3
render sharpy-train9 9 3000 third_person --photos "$WORK/photos" --occlusion 0.5 --fists 0.3 --wide-turns 0.7
render sharpy-train10 10 3000 third_person --photos "$WORK/photos" --occlusion 0.5 --fists 0.3 --wide-turns 0.3 \
  --hyperextension 0.5
render sharpy-eval 999 200
render sharpy-eval-ego 998 200 egocentric
render sharpy-eval-occlusion 997 300 third_person --photos "$WORK/photos" --occlusion 1
