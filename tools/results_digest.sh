#!/usr/bin/env bash
# Proves that a change of the code left the results alone: runs every example graph and compares
# the SHA-256 of each JSONL file it writes with examples/results.sha256. A graph that cannot run
# here (it reads a recording, or a model this build does not ship) is listed as skipped with its
# error; if it ran when the digests were written, its missing lines show up as a difference.
#   tools/results_digest.sh           # compare; exit status 1 and the differing files on a change
#   tools/results_digest.sh --write   # record the current digests (after an intended change)
# Outputs in out/digest/. A digest that changes on purpose (a new model, a fixed bug) is rewritten
# with --write in the same commit, and the commit message says why.
# The learned graphs' digests may hold for one kind of CPU only (most likely because tract picks its matrix kernels by
# the CPU's instruction set): on another machine the network's outputs can differ in the last
# bits (seen on an AMD EPYC after digests written elsewhere: every learned graph differed, every
# oracle graph matched). Compare those on the machine that wrote them.
set -euo pipefail
cd "$(dirname "$0")/.."
write=false
[ "${1:-}" = "--write" ] && write=true
cargo build --release --quiet --bin sharpy
bin="${CARGO_TARGET_DIR:-target}/release/sharpy"
digests="$(mktemp)"
trap 'rm -f "$digests"' EXIT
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
    (cd out/digest && find "$name" -name '*.jsonl' | sort | xargs -r sha256sum) >>"$digests"
    wait
done
if $write; then
    cp "$digests" examples/results.sha256
    echo "wrote examples/results.sha256 ($(wc -l <examples/results.sha256) files)"
elif diff examples/results.sha256 "$digests" >/dev/null; then
    echo "results identical: $(wc -l <"$digests") files"
else
    echo "results differ (examples/results.sha256, then this run):"
    diff examples/results.sha256 "$digests" || true
    exit 1
fi
