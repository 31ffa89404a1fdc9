#!/usr/bin/env python3
"""The RGB-D contract's depth plane as the training recipe computes it, for the Rust node's test.

Writes detection/tests/fixtures/depth_plane_case.json: a seeded 40×30 depth image (mm, 15 % missing),
a crop box, the network input size and the plane that training/dataset.py's `resample` (nearest
neighbour) and `depth_plane` make of them; detection/tests/network_detector.rs checks that the node's
`depth_plane` gives the same values. Needs the training requirements (numpy, opencv, pillow).
Run from the repository root: `python3 tools/make_depth_plane_fixture.py`.
"""
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "training"))
from dataset import depth_plane, resample  # noqa: E402

OUT = os.path.join(os.path.dirname(__file__), "..", "detection", "tests", "fixtures", "depth_plane_case.json")

rng = np.random.default_rng(11)
h, w = 30, 40
depth = rng.integers(300, 2500, size=(h, w)).astype(np.uint16)
depth[rng.random((h, w)) < 0.15] = 0
box = (3.0, 2.0, 35.0, 26.0)  # x0, y0, x1, y1: a 32×24 crop
size = (16, 12)
frame = {"depth": depth, "mask": np.zeros((h, w), np.uint8), "color": np.zeros((h, w, 3), np.uint8),
         "corr": np.zeros((h, w, 3), np.uint16), "corr_scale": 65535.0}
_, _, _, sampled = resample(frame, box, *size)
plane = depth_plane(sampled)
with open(OUT, "w") as f:
    json.dump({"width": w, "height": h, "depth_mm": depth.ravel().tolist(),
               "roi": [box[0], box[1], box[2] - box[0], box[3] - box[1]],
               "input_size": list(size), "plane": [float(v) for v in plane.ravel()]}, f)
    f.write("\n")
print("wrote", os.path.normpath(OUT))
