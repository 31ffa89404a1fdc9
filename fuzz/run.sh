#!/usr/bin/env bash
# Coverage-guided fuzzing of every parser of outside data: each target of fuzz/fuzz_targets (the
# bodies are in tests/fuzz_targets/mod.rs) for RUNS executions (default 1000000) from a fixed
# libFuzzer seed, its corpus started from the committed fixtures and the inputs that
# `cargo test --test fuzz_replay` makes. Prints executions and findings per target; a crash
# leaves its input in fuzz/artifacts/TARGET/ (turn it into a regression test).
#   fuzz/run.sh [RUNS] [TARGET...]
#   fuzz/run.sh replay TARGET FILE...
# FUZZ_JOBS=N runs N fuzzing processes at a time for each target (default 1; the executions count
# across them).
# Needs the nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = replay ]; then
    # fuzz/run.sh replay TARGET FILE...: runs the inputs once each, timing them (1 s limit).
    target="$2"
    shift 2
    build=(--no-default-features)
    [ "$target" = onnx ] && build=(--target-dir fuzz/target-onnx)
    exec cargo +nightly fuzz run --release "${build[@]}" "$target" "$@" -- -runs=1 -timeout=1 -rss_limit_mb=2048
fi
runs="${1:-1000000}"
jobs="${FUZZ_JOBS:-1}"
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(graph graph_structured set npy npz mcap mcap_structured realsense_bag wire camera_message h2o_text png jsonl prior onnx)
cargo test --release --quiet --test fuzz_replay >/dev/null
seeds="${CARGO_TARGET_DIR:-target}/fuzz-seeds"
for t in "${targets[@]}"; do
    corpus="fuzz/corpus/$t"
    mkdir -p "$corpus" "fuzz/artifacts/$t"
    cp -n "$seeds/$t"/* "$corpus/" 2>/dev/null || true
    log="fuzz/artifacts/$t/run.log"
    started="fuzz/artifacts/$t/.started"
    touch "$started"
    status=ok
    # Only the ONNX target needs tract: the others build without it (a much shorter instrumented
    # build). It builds in a folder of its own, so that its long build does not hold the others'.
    build=(--no-default-features)
    [ "$t" = onnx ] && build=(--target-dir fuzz/target-onnx)
    # -timeout=1: an input that takes over a second is reported as a hang. libFuzzer's clock is
    # wall time, so on a busy machine a fast input can time out: fork mode records each timeout
    # (fuzz/artifacts/TARGET/timeout-*) and goes on; rerun such an input on an idle machine
    # (`fuzz/run.sh replay TARGET FILE`) to tell a hang from a starved fuzzer. A crash or an
    # out-of-memory stops the run.
    cargo +nightly fuzz run --release "${build[@]}" "$t" "$corpus" -- -runs="$runs" -seed=1 -timeout=1 -rss_limit_mb=2048 \
        -fork="$jobs" -ignore_timeouts=1 -ignore_ooms=0 -ignore_crashes=0 \
        -artifact_prefix="fuzz/artifacts/$t/" >"$log" 2>&1 || status="FAILED (see $log)"
    # The total when the run went to its end, else the last status line's count.
    execs=$(grep -oE '^INFO: fuzzed for [0-9]+' "$log" | grep -oE '[0-9]+$' | tail -n1 || true)
    [ -z "$execs" ] && execs=$(grep -oE '^#[0-9]+' "$log" | tail -n1 | tr -d '#' || true)
    found=$(find "fuzz/artifacts/$t" -newer "$started" \( -name 'crash-*' -o -name 'timeout-*' -o -name 'oom-*' \) | wc -l)
    echo "$t: ${execs:-0} executions, $found finding(s), $status"
done
