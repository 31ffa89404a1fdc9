"""Evaluates an exported dense-detector ONNX model on a held-out `sharpy synth export`.

The frames must be rendered with seeds never used in training (the recipe uses seed 1 for
training and seed 999 for evaluation). Runs onnxruntime only (no torch needed).

Two modes, both reported:
  * ``full``: the whole frame resized to the network input (the node's first frame / lost track);
  * ``roi``: the union of the ground-truth boxes ± ``--roi-pad`` frame pixels, widened to the
    network's aspect (the node's tracking crop; 150 px at 640×480 is 75 px at 320×240).

Ground truth is resampled to the network input with nearest neighbour. Figures (issue 7 targets):
  * mask IoU: per ground-truth hand, IoU of (pred label == its side) vs its mask, averaged over
    hands (target ≥ 0.85); also the foreground IoU (any hand vs any hand), pooled over pixels;
  * side accuracy: a hand counts correct when the majority of the hand labels predicted inside its
    mask is its side (target ≥ 95 %);
  * F error: mean |F − F_gt| per channel over ground-truth hand pixels (target ≤ 0.05).
Segment-label accuracy d(F) needs the mesh's correspondence colouring and is checked on the Rust
side, not here.

Example:
  python evaluate.py --onnx /tmp/sharpy-run/detector_dense.onnx --data /tmp/sharpy-eval
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import onnxruntime as ort
from dataset import load_export, resample


def crop_for(fr, mode: str, pad: float, aspect: float, shape):
    """Returns the crop box (x0, y0, x1, y1) in frame pixels for a mode."""
    h, w = shape
    if mode == "full" or not fr["boxes"]:
        return 0.0, 0.0, float(w), float(h)
    b = np.array(fr["boxes"], dtype=np.float64)
    x0, y0 = b[:, 0].min() - pad, b[:, 1].min() - pad
    x1, y1 = b[:, 2].max() + pad, b[:, 3].max() + pad
    cw, ch = x1 - x0, y1 - y0
    if cw / ch < aspect:
        cw = ch * aspect
    else:
        ch = cw / aspect
    cw, ch = min(cw, w), min(ch, h)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    x0 = float(np.clip(cx - cw / 2, 0, w - cw))
    y0 = float(np.clip(cy - ch / 2, 0, h - ch))
    return x0, y0, x0 + cw, y0 + ch


def sample(fr, box, width, height):
    """Network input (1,3,H,W), resampled exactly like the node, and nearest-resampled truth."""
    img, mask, corr = resample(fr, box, width, height)
    x = img.transpose(2, 0, 1)[None]
    return np.ascontiguousarray(x), mask, corr


def evaluate(sess, frames, mode: str, pad: float):
    """Returns the figures for one mode."""
    _, _, height, width = sess.get_inputs()[0].shape
    ious, sides, fg_inter, fg_union = [], [], 0, 0
    f_abs, f_n = np.zeros(3), 0
    for fr in frames:
        box = crop_for(fr, mode, pad, width / height, fr["mask"].shape)
        x, mask, corr = sample(fr, box, width, height)
        logits, pc = sess.run(["logits", "correspondence"], {"image": x})
        pred = logits[0].argmax(0)
        fg_inter += int(((pred > 0) & (mask > 0)).sum())
        fg_union += int(((pred > 0) | (mask > 0)).sum())
        for side in (1, 2):
            gt = mask == side
            if gt.sum() < 20:  # hands that are (almost) unseen at this resolution
                continue
            p = pred == side
            ious.append((p & gt).sum() / (p | gt).sum())
            inside = pred[gt]
            nl, nr = int((inside == 1).sum()), int((inside == 2).sum())
            sides.append((nl > nr) == (side == 1) and nl != nr)
        hand = mask > 0
        if hand.any():
            f_abs += np.abs(pc[0].transpose(1, 2, 0)[hand] - corr[hand]).sum(0)
            f_n += int(hand.sum())
    return {
        "mode": mode,
        "hands": len(ious),
        "mask_iou": float(np.mean(ious)) if ious else None,
        "foreground_iou": fg_inter / max(fg_union, 1),
        "side_accuracy": float(np.mean(sides)) if sides else None,
        "f_error_per_channel": (f_abs / max(f_n, 1)).round(4).tolist(),
    }


def main():
    """Parses arguments, evaluates both modes, prints JSON and checks the targets."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--onnx", required=True)
    p.add_argument("--data", required=True, help="held-out export (seed unseen in training)")
    p.add_argument("--roi-pad", type=float, default=75.0)
    p.add_argument("--json", help="also write the figures here")
    args = p.parse_args()
    frames = load_export(args.data)
    sess = ort.InferenceSession(args.onnx, providers=["CPUExecutionProvider"])
    results = [evaluate(sess, frames, m, args.roi_pad) for m in ("full", "roi")]
    for r in results:
        r["meets_targets"] = bool(
            r["mask_iou"] is not None and r["mask_iou"] >= 0.85
            and r["side_accuracy"] >= 0.95 and max(r["f_error_per_channel"]) <= 0.05
        )
        print(json.dumps(r))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"frames": len(frames), "results": results}, f, indent=2)


if __name__ == "__main__":
    main()
