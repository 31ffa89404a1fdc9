#!/usr/bin/env python3
"""Compares (or records) the accuracy figures of every example graph's results: the numbers
`sharpy eval --json` reports for each results JSONL under OUT, against examples/results_metrics.json.
tools/results_metrics.sh runs the graphs and calls this; Python's standard library only.

A figure passes when |now − then| ≤ tol · max(1, |then|). The tolerance is 1e-9 for the graphs
with the ground-truth detector (plain IEEE arithmetic, no learned model). Graphs with the learned
detector (`_learned`, `track_learned*`, `track_live`, `remote_tracker`) get 1e-6: tract picks its
matrix kernels by the CPU, so their last bits differ between CPU kinds (tools/edge_check.sh
measured the main job's MEPE 8e-8 mm apart between x86_64 and aarch64). Bit-equality is promised
only between thread counts, and tests/cli.rs checks that on whole files.
  tools/results_metrics.py compare OUT examples/results_metrics.json
  tools/results_metrics.py write OUT examples/results_metrics.json
"""

import json
import os
import sys

LEARNED = ("_learned", "track_learned", "track_live", "remote_tracker")


def tolerance(name):
    return 1e-6 if any(k in name for k in LEARNED) else 1e-9


def figures(value, prefix=""):
    """The numeric leaves of an eval report, by path."""
    out = {}
    if isinstance(value, dict):
        for k, v in value.items():
            out.update(figures(v, f"{prefix}.{k}" if prefix else k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            key = value[i].get("side") if isinstance(v, dict) and "side" in v else str(i)
            out.update(figures(v, f"{prefix}[{key}]"))
    elif isinstance(value, bool) or value is None or isinstance(value, str):
        out[prefix] = value
    elif isinstance(value, (int, float)):
        out[prefix] = value
    return out


def collect(root):
    reports = {}
    for dirpath, _, files in os.walk(root):
        for f in sorted(files):
            if f.endswith(".metrics.json"):
                path = os.path.join(dirpath, f)
                name = os.path.relpath(path, root)[: -len(".metrics.json")] + ".jsonl"
                with open(path) as fh:
                    reports[name] = figures(json.load(fh))
    return dict(sorted(reports.items()))


def main():
    if len(sys.argv) != 4 or sys.argv[1] not in ("compare", "write"):
        sys.exit(__doc__)
    mode, root, recorded = sys.argv[1:]
    now = collect(root)
    if mode == "write":
        with open(recorded, "w") as f:
            json.dump(now, f, indent=1, sort_keys=True)
            f.write("\n")
        print(f"wrote {recorded}: {len(now)} results files, {sum(len(v) for v in now.values())} figures")
        return
    with open(recorded) as f:
        then = json.load(f)
    problems = []
    for name in sorted(set(then) | set(now)):
        if name not in now:
            problems.append(f"{name}: not produced this time")
            continue
        if name not in then:
            problems.append(f"{name}: new (record it with --write)")
            continue
        tol = tolerance(name)
        for key in sorted(set(then[name]) | set(now[name])):
            a, b = then[name].get(key, "missing"), now[name].get(key, "missing")
            if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
                if abs(b - a) > tol * max(1.0, abs(a)):
                    problems.append(f"{name}: {key} {a} -> {b}")
            elif a != b:
                problems.append(f"{name}: {key} {a} -> {b}")
    if problems:
        print(f"figures differ ({len(problems)}):")
        for p in problems:
            print("  " + p)
        sys.exit(1)
    print(f"figures within tolerance: {len(now)} results files, {sum(len(v) for v in now.values())} figures")


if __name__ == "__main__":
    main()
