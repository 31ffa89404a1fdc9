#!/usr/bin/env python3
"""Runs MediaPipe's own Python Hands solution (mediapipe 0.10.14) on RGB images and writes its hands
as JSON: the reference that the Rust detector's (sharpy-landmarks) landmarks are tested against.

It belongs in tools/ only: nothing in the Rust build or its tests runs it; it makes the reference
JSON that tests compare with. Settings are MediaPipe's `mp.solutions.hands.Hands` with
model_complexity=1, max_num_hands=2, min_detection_confidence=0.5 (and MediaPipe's default
min_tracking_confidence=0.5), i.e. the palm_detection_full + hand_landmark_full models that
tools/mediapipe_models.py converts.

Modes:
  --mode static   static_image_mode=True: every image is run on its own (palm detection each time).
  --mode video    static_image_mode=False: the images are frames in the order given, and MediaPipe
                  tracks hands from one to the next (palm detection only when it has lost them).

Output (--out FILE):
  {"mediapipe": "0.10.14", "mode": "static"|"video", "settings": {...},
   "frames": [{"image": basename, "width": W, "height": H,
               "hands": [{"label": "Left"|"Right", "score": s,
                          "landmarks_px": [[x, y, z], ...21],
                          "world": [[x, y, z], ...21]}]}]}
  - label/score: MediaPipe's handedness, unmodified. MediaPipe assumes a mirrored (selfie) image,
    so on an unmirrored camera image its "Left" is usually the person's right hand.
  - landmarks_px: MediaPipe's normalized landmarks times the image size: x * W, y * H in pixels,
    and z * W (MediaPipe's relative depth, wrist-relative, same scale as x; smaller is nearer).
  - world: MediaPipe's world landmarks in metres (origin near the hand's centre).
  - hands are in MediaPipe's output order; floats are rounded to 4 decimals.

Usage (a venv outside the repository):
    python3 -m venv /tmp/mpvenv && /tmp/mpvenv/bin/pip install mediapipe==0.10.14
    /tmp/mpvenv/bin/python tools/mediapipe_reference.py --mode static --out ref.json a.png b.jpg
"""
from __future__ import annotations

import argparse
import json
import os
import re
import sys
import warnings
from pathlib import Path

MEDIAPIPE_VERSION = "0.10.14"
DECIMALS = 4


class ToolError(Exception):
    """An error the user can act on; printed without a traceback."""


def load_rgb(path: Path):
    """The image as a contiguous HxWx3 uint8 RGB array."""
    import numpy as np
    from PIL import Image, UnidentifiedImageError

    if not path.is_file():
        raise ToolError(f"{path}: no such file")
    try:
        with Image.open(path) as im:
            if im.mode not in ("RGB", "RGBA", "L", "P"):
                print(f"note: {path.name}: mode {im.mode} converted to RGB", file=sys.stderr)
            return np.ascontiguousarray(np.asarray(im.convert("RGB"), dtype=np.uint8))
    except UnidentifiedImageError:
        raise ToolError(f"{path}: not an image that Pillow can read (PNG or JPEG expected)")


_NUMBER_LIST = re.compile(r"\[\s*(-?[0-9][0-9.eE+-]*(?:,\s*-?[0-9][0-9.eE+-]*)*)\s*\]")


def to_json(doc) -> str:
    """Indented JSON with each list of numbers (a landmark) on one line, for readable diffs."""
    text = json.dumps(doc, indent=1)
    return _NUMBER_LIST.sub(lambda m: "[" + ", ".join(m.group(1).replace(",", " ").split()) + "]", text)


def r(v: float) -> float:
    return round(float(v), DECIMALS)


def hands_of(result, width: int, height: int) -> list[dict]:
    if not result.multi_hand_landmarks:
        return []
    hands = []
    worlds = result.multi_hand_world_landmarks or [None] * len(result.multi_hand_landmarks)
    for lms, handedness, world in zip(result.multi_hand_landmarks, result.multi_handedness, worlds):
        top = handedness.classification[0]
        hands.append({
            "label": top.label,
            "score": r(top.score),
            "landmarks_px": [[r(p.x * width), r(p.y * height), r(p.z * width)] for p in lms.landmark],
            "world": [[r(p.x), r(p.y), r(p.z)] for p in world.landmark] if world is not None else None,
        })
    return hands


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("images", nargs="+", type=Path, help="RGB images (PNG or JPEG), in frame order")
    ap.add_argument("--mode", choices=("static", "video"), default="static",
                    help="static: every image on its own; video: frames in order, with tracking")
    ap.add_argument("--out", type=Path, required=True, help="JSON file to write")
    ap.add_argument("--model-complexity", type=int, choices=(0, 1), default=1)
    ap.add_argument("--max-num-hands", type=int, default=2)
    ap.add_argument("--min-detection-confidence", type=float, default=0.5)
    ap.add_argument("--min-tracking-confidence", type=float, default=0.5)
    args = ap.parse_args(argv)

    os.environ.setdefault("GLOG_minloglevel", "2")  # quiet MediaPipe's C++ logging
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    warnings.filterwarnings("ignore", message="SymbolDatabase.GetPrototype", category=UserWarning)
    try:
        import mediapipe as mp
    except ImportError:
        raise ToolError(f"mediapipe is not installed: pip install mediapipe=={MEDIAPIPE_VERSION}")
    if mp.__version__ != MEDIAPIPE_VERSION:
        raise ToolError(f"mediapipe {mp.__version__} is installed; the reference is {MEDIAPIPE_VERSION} "
                        f"(pip install mediapipe=={MEDIAPIPE_VERSION})")

    frames_rgb = [(p, load_rgb(p)) for p in args.images]  # fail on a bad path before running
    settings = {
        "static_image_mode": args.mode == "static",
        "model_complexity": args.model_complexity,
        "max_num_hands": args.max_num_hands,
        "min_detection_confidence": args.min_detection_confidence,
        "min_tracking_confidence": args.min_tracking_confidence,
    }
    frames = []
    with mp.solutions.hands.Hands(**settings) as hands:
        for path, rgb in frames_rgb:
            height, width = rgb.shape[:2]
            result = hands.process(rgb)
            found = hands_of(result, width, height)
            frames.append({"image": path.name, "width": width, "height": height, "hands": found})
            summary = "; ".join(
                f"{h['label']} {h['score']:.3f} wrist ({h['landmarks_px'][0][0]:.1f}, "
                f"{h['landmarks_px'][0][1]:.1f})" for h in found
            ) or "no hand"
            print(f"{path.name} {width}x{height}: {len(found)} hand(s): {summary}")

    doc = {"mediapipe": MEDIAPIPE_VERSION, "mode": args.mode, "settings": settings, "frames": frames}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    text = to_json(doc)
    assert json.loads(text) == doc
    args.out.write_text(text + "\n")
    print(f"wrote {args.out} ({len(frames)} frame(s))")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except ToolError as e:
        sys.exit(f"error: {e}")
