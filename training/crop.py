"""The tracking crop of the `network` node (`roi_for` in detection/src/network/input.rs), in the
same arithmetic: what evaluate.py's ``roi`` mode crops, so that the recipe measures the crops the
product feeds the model. tools/make_crop_fixture.py records cases of it that a Rust test holds
`roi_for` to, exactly.

The rule: the union of the boxes, grown on each side by ``margin`` times the largest box's longer
side (rounded half away from zero, in f32) and clipped to the frame; widened to the network's
aspect; never smaller than the network input (never magnified); at most the frame, rounded up to
whole pixels; centred on the grown box and moved inside the frame, its corner rounded down.
"""

from __future__ import annotations

import math

import numpy as np

f32 = np.float32


def crop_for(boxes, margin: float, size, frame_size):
    """The crop (x0, y0, x1, y1) in frame pixels for integer ``boxes`` [(x0, y0, x1, y1), ...],
    the network input ``size`` (width, height) and the frame's ``frame_size`` (width, height);
    the whole frame without boxes."""
    fw, fh = frame_size
    full = (0.0, 0.0, float(fw), float(fh))
    if len(boxes) == 0:
        return full
    b = [[int(v) for v in box] for box in boxes]
    ux0, uy0 = min(x[0] for x in b), min(x[1] for x in b)
    ux1, uy1 = max(x[2] for x in b), max(x[3] for x in b)
    hand = max(max(x[2] - x[0], x[3] - x[1]) for x in b)
    grown = f32(max(margin, 0.0)) * f32(hand)
    pad = int(math.floor(float(grown) + 0.5)) if grown >= 0 else 0
    x0, y0 = max(ux0 - pad, 0), max(uy0 - pad, 0)
    x1, y1 = min(ux1 + pad, fw), min(uy1 + pad, fh)
    w, h = f32(x1 - x0), f32(y1 - y0)
    if w <= 0 or h <= 0 or size[0] == 0 or size[1] == 0:
        return full
    aspect = f32(size[0]) / f32(size[1])
    if w / h < aspect:
        w = h * aspect
    else:
        h = w / aspect
    if w < f32(size[0]):
        w, h = f32(size[0]), f32(size[1])
    w = f32(math.ceil(min(w, f32(fw))))
    h = f32(math.ceil(min(h, f32(fh))))

    def place(lo, hi, extent, limit):
        c = f32(lo + hi) / f32(2.0)
        corner = f32(math.floor(c - extent / f32(2.0)))
        return float(min(max(corner, f32(0.0)), max(f32(limit) - extent, f32(0.0))))

    cx0, cy0 = place(x0, x1, w, fw), place(y0, y1, h, fh)
    cw, ch = float(min(w, f32(fw))), float(min(h, f32(fh)))
    return cx0, cy0, cx0 + cw, cy0 + ch
