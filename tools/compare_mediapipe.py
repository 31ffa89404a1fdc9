#!/usr/bin/env python3
"""Holds a results file's fitted hands against MediaPipe Hands' own Python pipeline on a recording.

Real recordings have no ground truth; MediaPipe Hands (0.10.14, static mode, the reference
`tools/mediapipe_reference.py` writes) is the yardstick the tracker's fits on real frames are held
against. For an H2O-layout folder (rgb/NNNNNN.png, depth/NNNNNN.png in mm, cam_intrinsics.txt
"fx fy cx cy width height") and a `results.jsonl` from `sharpy run` on it, it reports per frame and
overall: the hands MediaPipe finds, how many of them we track and do not report lost, the hands we
report that MediaPipe does not find (false hands), whether the sides agree, the median
2D error of our projected keypoints in palm lengths (wrist to middle MCP, MediaPipe's), PCK at 0.3
palm lengths, and the median 3D distance of our keypoints to MediaPipe's landmarks back-projected
through the observed depth (5 x 5 median). Hands are paired by place (nearest median reprojection
error, at most one palm length), not by side, so that a side either pipeline reads wrong does not
pair a hand with the other one.
MediaPipe's label names the side of a mirrored image: "Left" is the right hand of an unmirrored
camera image.

    python3 tools/mediapipe_reference.py --mode static --out REF.json DIR/rgb/*.png
    python3 tools/compare_mediapipe.py --folder DIR --results out/X/results.jsonl --reference REF.json

Python only in tools/: this is a check, never on the path of `sharpy run`.
"""

import argparse
import json
import math
import sys
from pathlib import Path

PCK_PALM = 0.3
WRIST, MIDDLE_MCP = 0, 9


def median(v):
    v = sorted(v)
    return v[len(v) // 2] if v else float("nan")


def load_intrinsics(folder):
    f = Path(folder) / "cam_intrinsics.txt"
    try:
        vals = [float(x) for x in f.read_text().split()]
        return vals[0], vals[1], vals[2], vals[3]
    except (OSError, ValueError, IndexError) as e:
        sys.exit(f"{f}: not 'fx fy cx cy width height' ({e})")


def depth_window_mm(depth, x, y):
    """The median of the measured depths (mm) of the 5 x 5 window at pixel (x, y), or None."""
    h, w = depth.shape
    cx, cy = int(math.floor(x)), int(math.floor(y))
    vals = [int(depth[j, i]) for j in range(cy - 2, cy + 3) for i in range(cx - 2, cx + 3)
            if 0 <= i < w and 0 <= j < h and depth[j, i] > 0]
    return sorted(vals)[len(vals) // 2] if vals else None


def reprojection_errors(keypoints, landmarks, k):
    """Pixel distance of each projected keypoint to its landmark (inf behind the camera)."""
    fx, fy, cx, cy = k
    out = []
    for (x, y, z), l in zip(keypoints, landmarks):
        out.append(math.dist((fx * x / z + cx, fy * y / z + cy), l[:2]) if z > 1e-6 else float("inf"))
    return out


def pair_hands(reference, ours, k):
    """MediaPipe hand index -> our hand index, nearest first (median reprojection error in palm
    lengths), each hand used once and no pair beyond one palm length. Pairing by place, not by
    side, so that a hand whose side either pipeline reads wrong is still compared with itself."""
    cand = []
    for i, mp in enumerate(reference):
        lm = mp["landmarks_px"]
        palm = math.dist(lm[WRIST][:2], lm[MIDDLE_MCP][:2])
        for j, h in enumerate(ours):
            e = median(reprojection_errors(h["keypoints"], lm, k)) / palm
            if e <= 1.0:
                cand.append((e, i, j))
    pairs, used = {}, set()
    for e, i, j in sorted(cand):
        if i not in pairs and j not in used:
            pairs[i] = j
            used.add(j)
    return pairs


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--folder", required=True, help="the recording (H2O layout)")
    ap.add_argument("--results", required=True, help="results.jsonl of a run on it")
    ap.add_argument("--reference", required=True, help="tools/mediapipe_reference.py --mode static JSON")
    ap.add_argument("--json", help="write the figures here as well")
    args = ap.parse_args()
    import numpy as np
    from PIL import Image

    fx, fy, cx, cy = load_intrinsics(args.folder)
    ref = json.loads(Path(args.reference).read_text())
    by_image = {f["image"]: f for f in ref["frames"]}
    rows = [json.loads(line) for line in Path(args.results).read_text().splitlines() if line.strip()]
    names = sorted(p.name for p in (Path(args.folder) / "rgb").glob("*.png"))
    found = tracked = not_lost = sides_agree = 0
    errors, errors3d, pck_hits = [], [], []
    false_hands = 0
    per_frame = []
    for k, row in enumerate(rows):
        if k >= len(names):
            break
        name = names[k]
        frame = by_image.get(name)
        if frame is None:
            continue
        depth = np.array(Image.open(Path(args.folder) / "depth" / name))
        ours = row.get("hands", [])
        pairs = pair_hands(frame["hands"], ours, (fx, fy, cx, cy))
        false_hands += len(ours) - len(pairs)
        line = {"frame": name, "mediapipe_hands": len(frame["hands"]), "hands": []}
        for i, mp in enumerate(frame["hands"]):
            found += 1
            side = "right" if mp["label"] == "Left" else "left"
            lm = mp["landmarks_px"]
            palm = math.dist(lm[WRIST][:2], lm[MIDDLE_MCP][:2])
            hand = ours[pairs[i]] if i in pairs else None
            entry = {"mediapipe_side": side, "tracked": hand is not None}
            if hand is not None:
                tracked += 1
                lost = hand.get("status") == "lost"
                not_lost += 0 if lost else 1
                sides_agree += hand.get("side") == side
                d2 = [e / palm for e in reprojection_errors(hand["keypoints"], lm, (fx, fy, cx, cy))]
                for (x, y, z), l in zip(hand["keypoints"], lm):
                    mm = depth_window_mm(depth, l[0], l[1])
                    if mm is not None and z > 1e-6:
                        zl = mm / 1000.0
                        p = ((l[0] - cx) * zl / fx, (l[1] - cy) * zl / fy, zl)
                        errors3d.append(1000.0 * math.dist(p, (x, y, z)))
                errors.extend(d2)
                pck_hits.extend(e <= PCK_PALM for e in d2)
                entry.update(side=hand.get("side"), lost=lost, median_error_palm=round(median(d2), 4))
            line["hands"].append(entry)
        per_frame.append(line)
        print(json.dumps(line))
    summary = {
        "mediapipe_hands": found,
        "tracked": tracked,
        "tracked_not_lost": not_lost,
        "sides_agree": sides_agree,
        "false_hands": false_hands,
        "median_2d_error_palm": round(median(errors), 4),
        "pck_0.3_palm_percent": round(100.0 * sum(pck_hits) / max(1, len(pck_hits)), 2),
        "median_3d_to_landmark_surface_mm": round(median(errors3d), 2),
    }
    print(json.dumps(summary))
    if args.json:
        Path(args.json).write_text(json.dumps({"frames": per_frame, "summary": summary}, indent=1))


if __name__ == "__main__":
    main()
