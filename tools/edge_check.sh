#!/usr/bin/env bash
# The aarch64 edge build, checked end to end: installs what it needs (the Rust target, Debian's
# cross gcc and qemu-user), cross-builds the default and the --no-default-features binaries, runs
# them under qemu-aarch64 and holds their results against the x86_64 build's:
#   - the main job (track_learned.ron, the learned detector) and the same pipeline with the
#     ground-truth detector (track_synthetic.ron, what a --no-default-features build runs),
#     30 frames each: MEPE within 1e-6 mm;
#   - the real-frame graph (track_folder.ron: MediaPipe Hands and the network) on the
#     KeypointFusion fixture: the largest keypoint difference, printed, within 1 mm.
# It prints the binaries' sizes (as built and stripped) and each step's time.
#   tools/edge_check.sh            # everything (a cold cross build takes about 25 min on 2 cores)
#   EDGE_FRAMES=10 tools/edge_check.sh
#   tools/edge_check.sh check      # what CI runs: the install and `cargo check` of the workspace
#                                  # for aarch64 with both feature sets, nothing run
set -euo pipefail
cd "$(dirname "$0")/.."
TARGET=aarch64-unknown-linux-gnu
FRAMES=${EDGE_FRAMES:-30}
OUT=${EDGE_OUT:-target/edge_check}
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
export CC_aarch64_unknown_linux_gnu=aarch64-linux-gnu-gcc
QEMU=(qemu-aarch64 -L /usr/aarch64-linux-gnu)

step() { echo "== $*"; }
timed() { local t0=$SECONDS; "$@"; echo "   ($((SECONDS - t0)) s)"; }

# Debian packages, installed where their command is missing (as root, or through sudo).
install() { # COMMAND PACKAGE
    command -v "$1" > /dev/null && return
    local as=()
    [[ $(id -u) == 0 ]] || as=(sudo)
    export DEBIAN_FRONTEND=noninteractive
    "${as[@]}" apt-get install -y "$2" > /dev/null \
        || { "${as[@]}" apt-get update > /dev/null && "${as[@]}" apt-get install -y "$2" > /dev/null; }
}

step "installing the aarch64 target and cross gcc (and, to run, qemu-user) where missing"
rustup target list --installed | grep -qx "$TARGET" || rustup target add "$TARGET"
install aarch64-linux-gnu-gcc gcc-aarch64-linux-gnu
[[ ${1:-} == check ]] || install qemu-aarch64 qemu-user

if [[ ${1:-} == check ]]; then
    step "cargo check --target $TARGET (default features)"
    timed cargo check --release --quiet --workspace --target "$TARGET"
    step "cargo check --target $TARGET --no-default-features"
    timed cargo check --release --quiet --workspace --target "$TARGET" --no-default-features
    exit 0
fi

mkdir -p "$OUT/bin"
step "building: x86_64 (default features)"
timed cargo build --release --quiet --bin sharpy
cp target/release/sharpy "$OUT/bin/sharpy-x86_64"
step "cross-building: $TARGET, --no-default-features"
timed cargo build --release --quiet --target "$TARGET" --bin sharpy --no-default-features
cp "target/$TARGET/release/sharpy" "$OUT/bin/sharpy-aarch64-minimal"
step "cross-building: $TARGET, default features"
timed cargo build --release --quiet --target "$TARGET" --bin sharpy
cp "target/$TARGET/release/sharpy" "$OUT/bin/sharpy-aarch64"

step "sizes (MB, as built / stripped)"
for b in sharpy-x86_64 sharpy-aarch64 sharpy-aarch64-minimal; do
    strip_tool=strip
    [[ $b == *aarch64* ]] && strip_tool=aarch64-linux-gnu-strip
    "$strip_tool" -o "$OUT/bin/$b.stripped" "$OUT/bin/$b"
    echo "   $b: $(( $(stat -c %s "$OUT/bin/$b") / 1000000 )) / $(( $(stat -c %s "$OUT/bin/$b.stripped") / 1000000 ))"
done

run() { # NAME RUNNER... -- ARGS: one run into $OUT/NAME
    local name=$1; shift
    local runner=()
    while [[ $1 != -- ]]; do runner+=("$1"); shift; done
    shift
    "${runner[@]}" run "$@" --quiet --out "$OUT/$name" > "$OUT/$name.log" 2>&1 \
        || { cat "$OUT/$name.log"; echo "edge check: $name failed" >&2; exit 1; }
}
mepe() { python3 -c "import json,sys; print(repr(json.load(open(sys.argv[1]))['all']['mepe_mm']))" "$1"; }

status=0
for case in "learned examples/track_learned.ron sharpy-aarch64" "synthetic examples/track_synthetic.ron sharpy-aarch64-minimal"; do
    read -r name graph arm <<< "$case"
    step "$graph, $FRAMES frames: x86_64 and $arm under qemu"
    timed run "$name-x86_64" "$OUT/bin/sharpy-x86_64" -- "$graph" --set "source.frames=$FRAMES"
    timed run "$name-aarch64" "${QEMU[@]}" "$OUT/bin/$arm" -- "$graph" --set "source.frames=$FRAMES"
    a=$(mepe "$OUT/$name-x86_64/metrics.json")
    b=$(mepe "$OUT/$name-aarch64/metrics.json")
    diff=$(python3 -c "print(abs($a - $b))")
    echo "   MEPE x86_64 $a mm, aarch64 $b mm, difference $diff mm"
    python3 -c "import sys; sys.exit(0 if $diff <= 1e-6 else 1)" || { echo "   differ by more than 1e-6 mm" >&2; status=1; }
done

step "examples/track_folder.ron (MediaPipe Hands and the network) on the KeypointFusion frame"
fixture=tests/fixtures/keypointfusion
timed run real-x86_64 "$OUT/bin/sharpy-x86_64" -- examples/track_folder.ron --set "source.path=$fixture"
timed run real-aarch64 "${QEMU[@]}" "$OUT/bin/sharpy-aarch64" -- examples/track_folder.ron --set "source.path=$fixture"
python3 - "$OUT/real-x86_64/results.jsonl" "$OUT/real-aarch64/results.jsonl" <<'EOF' || status=1
import json, math, sys
rows = [[json.loads(l) for l in open(p) if l.strip()] for p in sys.argv[1:]]
worst, hands = 0.0, 0
for a, b in zip(*rows):
    if [h["side"] for h in a["hands"]] != [h["side"] for h in b["hands"]]:
        sys.exit(f"   frame {a['frame']}: hands {[h['side'] for h in a['hands']]} on x86_64, {[h['side'] for h in b['hands']]} on aarch64")
    for ha, hb in zip(a["hands"], b["hands"]):
        hands += 1
        worst = max(worst, max(1000 * math.dist(p, q) for p, q in zip(ha["keypoints"], hb["keypoints"])))
print(f"   {hands} hand(s); largest keypoint difference {worst:.3g} mm")
sys.exit(0 if worst <= 1.0 else 1)
EOF
[[ $status == 0 ]] && echo "edge check: passed" || echo "edge check: FAILED" >&2
exit $status
