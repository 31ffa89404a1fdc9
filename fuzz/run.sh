#!/usr/bin/env bash
# Coverage-guided fuzzing of every parser of outside data: each target of fuzz/fuzz_targets (the
# bodies are in tests/fuzz_targets/mod.rs) for RUNS executions (default 1000000) from a fixed
# libFuzzer seed, its corpus started from the committed fixtures and the inputs that
# `cargo test --test fuzz_replay` makes. Prints executions and findings per target; a crash
# leaves its input in fuzz/artifacts/TARGET/ (turn it into a regression test).
#   fuzz/run.sh [RUNS] [TARGET...]
# Needs the nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`).
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${1:-1000000}"
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(graph graph_structured set npy npz mcap mcap_structured wire camera_message h2o_text png jsonl prior onnx)
cargo test --release --quiet --test fuzz_replay >/dev/null
seeds="${CARGO_TARGET_DIR:-target}/fuzz-seeds"
for t in "${targets[@]}"; do
    corpus="fuzz/corpus/$t"
    mkdir -p "$corpus" "fuzz/artifacts/$t"
    cp -n "$seeds/$t"/* "$corpus/" 2>/dev/null || true
    log="fuzz/artifacts/$t/run.log"
    status=ok
    # Only the ONNX target needs tract: the others build without it (a much shorter instrumented build).
    features=(--no-default-features)
    [ "$t" = onnx ] && features=()
    # -timeout=1: an input that takes over a second is reported as a hang.
    cargo +nightly fuzz run --release "${features[@]}" "$t" "$corpus" -- -runs="$runs" -seed=1 -timeout=1 -rss_limit_mb=2048 \
        -artifact_prefix="fuzz/artifacts/$t/" >"$log" 2>&1 || status="FAILED (see $log)"
    execs=$(grep -oE '^#[0-9]+' "$log" | tail -n1 | tr -d '#')
    found=$(find "fuzz/artifacts/$t" -name 'crash-*' -o -name 'timeout-*' -o -name 'oom-*' | wc -l)
    echo "$t: ${execs:-0} executions, $found finding(s), $status"
done
