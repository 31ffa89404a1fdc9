#!/usr/bin/env python3
"""How well a run's `lost` flags catch the fits that really are off: for a results.jsonl with
ground truth (a synthetic run), each fitted hand of a side the frame has is either off (its mean
keypoint error above --off mm) or not, and reported lost or not. Prints the confusion, recall
(off fits reported lost) and precision (lost fits that are off), and the same for fits far off
(above --far mm).

    python3 tools/lost_vs_truth.py out/track_learned/results.jsonl [--off 20] [--far 50]

Python only in tools/: a check, never on the path of `sharpy run`.
"""

import argparse
import json
import math
from pathlib import Path


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results", nargs="+", help="results.jsonl files of runs with ground truth")
    ap.add_argument("--off", type=float, default=20.0, help="mean keypoint error (mm) of a fit that is off")
    ap.add_argument("--far", type=float, default=50.0, help="mean keypoint error (mm) of a fit that is far off")
    args = ap.parse_args()
    for path in args.results:
        counts = {}
        for line in Path(path).read_text().splitlines():
            if not line.strip():
                continue
            row = json.loads(line)
            truth = (row.get("ground_truth") or {}).get("hands", [])
            for t in truth:
                est = [h for h in row.get("hands", []) if h.get("side") == t["side"]]
                if not est:
                    continue
                e = est[0]
                err = sum(1000 * math.dist(a, b) for a, b in zip(e["keypoints"], t["keypoints"])) / 21
                lost = e.get("status") == "lost"
                for name, limit in (("off", args.off), ("far", args.far)):
                    key = (name, err > limit, lost)
                    counts[key] = counts.get(key, 0) + 1
        out = {"file": path}
        for name, limit in (("off", args.off), ("far", args.far)):
            tp = counts.get((name, True, True), 0)
            fn = counts.get((name, True, False), 0)
            fp = counts.get((name, False, True), 0)
            tn = counts.get((name, False, False), 0)
            out[f"{name}>{limit:g}mm"] = {
                "off_and_lost": tp,
                "off_not_lost": fn,
                "fine_but_lost": fp,
                "fine_not_lost": tn,
                "recall_pct": round(100 * tp / (tp + fn), 1) if tp + fn else None,
                "precision_pct": round(100 * tp / (tp + fp), 1) if tp + fp else None,
            }
        print(json.dumps(out))


if __name__ == "__main__":
    main()
