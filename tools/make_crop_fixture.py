#!/usr/bin/env python3
"""Writes detection/tests/fixtures/crop_rule.json: cases of the training recipe's tracking crop
(training/crop.py, what evaluate.py's ``roi`` mode crops), which the Rust test
`the_tracking_crop_matches_the_training_recipe` holds the `network` node's `roi_for` to, exactly.

Cases (fixed seed): one or two boxes anywhere in frames of 320×240, 640×480 and 1280×720, inputs
of 160×120, 64×48 and 96×96, margins 0–0.5; boxes at the frame's edges, boxes smaller than the
input (never magnified) and boxes larger than the frame's height.
  python3 tools/make_crop_fixture.py            (numpy only)
"""

import json
import os
import sys

import numpy as np

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "..", "training"))
from crop import crop_for  # noqa: E402


def main():
    rng = np.random.RandomState(20261224)
    cases = []
    for k in range(120):
        fw, fh = [(320, 240), (640, 480), (1280, 720)][k % 3]
        size = [(160, 120), (64, 48), (96, 96)][(k // 3) % 3]
        margin = float(np.float32([0.0, 0.1, 0.2, 0.25, 0.5][k % 5]))
        boxes = []
        for _ in range(1 + k % 2):
            w = int(rng.randint(4, fw if k % 7 == 0 else fw // 3))
            h = int(rng.randint(4, fh if k % 11 == 0 else fh // 3))
            x0 = int(rng.randint(0, fw - w + 1)) if k % 5 else fw - w  # some at the right edge
            y0 = int(rng.randint(0, fh - h + 1)) if k % 4 else 0       # some at the top
            boxes.append([x0, y0, x0 + w, y0 + h])
        crop = crop_for(boxes, margin, size, (fw, fh))
        cases.append({"frame": [fw, fh], "input": list(size), "margin": margin, "boxes": boxes,
                      "crop": [float(v) for v in crop]})
    cases.append({"frame": [320, 240], "input": [64, 48], "margin": 0.25, "boxes": [],
                  "crop": list(crop_for([], 0.25, (64, 48), (320, 240)))})
    out = os.path.join(here, "..", "detection", "tests", "fixtures", "crop_rule.json")
    with open(out, "w") as f:
        json.dump({"source": "training/crop.py (tools/make_crop_fixture.py)", "cases": cases}, f, indent=0)
        f.write("\n")
    print(f"wrote {out}: {len(cases)} cases")


if __name__ == "__main__":
    main()
