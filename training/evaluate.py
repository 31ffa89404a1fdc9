"""Evaluates an exported dense-detector ONNX model on a held-out `sharpy synth export`.

The frames must be rendered with seeds never used in training (the recipe uses seed 1 for
training and seed 999 for evaluation). Runs onnxruntime only (no torch needed).

Two modes, both reported:
  * ``full``: the whole frame resized to the network input (the node's first frame / lost track);
  * ``roi``: the union of the ground-truth boxes grown by ``--roi-margin`` times the largest box's
    longer side, widened to the network's aspect and to at least the network's input size (the
    node's tracking crop, ``roi_margin``: the same rule at any frame size).

Ground truth is resampled to the network input with nearest neighbour. Figures (the learned detector's targets):
  * mask IoU: per ground-truth hand, IoU of (pred label == its side) vs its mask, averaged over
    hands (target ≥ 0.85); also the foreground IoU (any hand vs any hand), pooled over pixels;
  * side accuracy: a hand counts correct when the majority of the hand labels predicted inside its
    mask is its side (target ≥ 95 %);
  * F error: mean |F − F_gt| per channel over ground-truth hand pixels (target ≤ 0.05);
  * d(F) correct: the share of ground-truth hand pixels whose predicted F falls in the same segment
    bin as F_gt (the segment labels d() of the correspondence space, read from the manifest's
    ``label_bins``; pixels predicted as background count as wrong). Omitted for exports without
    the bins.
Models with a ``depth`` input (the RGB-D contract) get ``dataset.depth_plane`` of the crop.

``--by-visibility`` adds, for the frames with two hands (``roi`` mode), the side and d(F) figures
per bucket of a hand's visible share (its mask's pixels over the larger hand's): how the model does
on a hand partly hidden by the other (hand–hand occlusion exports, ``--occlusion 1``).

Example:
  python evaluate.py --onnx RUN/detector_dense.onnx --data WORK/sharpy-eval
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np
import onnxruntime as ort
import crop
from dataset import depth_plane, load_export, resample


def crop_for(fr, mode: str, margin: float, size, shape):
    """The crop box (x0, y0, x1, y1) in frame pixels for a mode; ``size`` is the network input
    (width, height). ``roi`` is the `network` node's tracking crop (crop.py)."""
    h, w = shape
    if mode == "full":
        return 0.0, 0.0, float(w), float(h)
    return crop.crop_for(fr["boxes"], margin, size, (w, h))


def label_bins(folder: str):
    """The segment bins of d() per side from an export's manifest, or None when it has none.

    Returns {mask value (1 left, 2 right): (hue_bounds, sat_bounds per finger)}.
    """
    with open(os.path.join(folder, "manifest.json")) as f:
        bins = json.load(f).get("label_bins")
    if not bins:
        return None
    return {mask_value: (np.asarray(bins[side]["hue_bounds"]),
                         [np.asarray(s) for s in bins[side]["sat_bounds"]])
            for mask_value, side in ((1, "left"), (2, "right"))}


def segment_of(f: np.ndarray, hue_bounds: np.ndarray, sat_bounds) -> np.ndarray:
    """d() of correspondence values f [N,3]: finger · 16 + segment (the Rust `label_of` bins)."""
    finger = (f[:, :1] >= hue_bounds[None]).sum(1)
    segment = np.zeros(len(f), np.int64)
    for k, sb in enumerate(sat_bounds):
        on = finger == k
        segment[on] = (f[on, 1:2] >= sb[None]).sum(1)
    return finger * 16 + segment


def predict_crop(predict, fr, mode: str, margin: float, width: int, height: int, rgbd: bool):
    """The model on one frame's crop for a mode, as the node sees it: returns the resampled truth
    (mask [H,W], F [H,W,3]) and the prediction (labels [H,W], F [H,W,3])."""
    box = crop_for(fr, mode, margin, (width, height), fr["mask"].shape)
    img, mask, corr, depth = resample(fr, box, width, height)
    x = np.ascontiguousarray(img.transpose(2, 0, 1)[None])
    d = depth_plane(depth)[None, None] if rgbd else None
    logits, pc = predict(x, d)
    return mask, corr, logits[0].argmax(0), pc[0].transpose(1, 2, 0)


def evaluate(predict, frames, mode: str, margin: float, width: int, height: int, rgbd: bool, bins=None):
    """Returns the figures for one mode; ``predict(image, depth)`` gives (logits, F) as numpy."""
    ious, sides, fg_inter, fg_union = [], [], 0, 0
    f_abs, f_n, label_ok = np.zeros(3), 0, 0
    for fr in frames:
        mask, corr, pred, pf = predict_crop(predict, fr, mode, margin, width, height, rgbd)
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
            f_abs += np.abs(pf[hand] - corr[hand]).sum(0)
            f_n += int(hand.sum())
            if bins:
                for side in (1, 2):
                    on = mask == side
                    if on.any():
                        hb, sb = bins[side]
                        same = segment_of(pf[on], hb, sb) == segment_of(corr[on], hb, sb)
                        label_ok += int((same & (pred[on] > 0)).sum())
    r = {
        "mode": mode,
        "hands": len(ious),
        "mask_iou": round(float(np.mean(ious)), 4) if ious else None,
        "foreground_iou": round(fg_inter / max(fg_union, 1), 4),
        "side_accuracy": round(float(np.mean(sides)), 4) if sides else None,
        "f_error_per_channel": (f_abs / max(f_n, 1)).round(4).tolist(),
    }
    if bins:
        r["label_accuracy"] = round(label_ok / max(f_n, 1), 4)
    return r


VISIBILITY_BUCKETS = ((0.0, 0.1), (0.1, 0.25), (0.25, 0.5), (0.5, 0.8), (0.8, 1.0))


def by_visibility(predict, frames, margin: float, width: int, height: int, rgbd: bool, bins):
    """Side and d(F) figures of the hands of two-hand frames, per bucket of visible share.

    A hand's visible share is its mask's pixel count over the larger hand's (at the network
    input, ``roi`` crop); per hand, ``side`` is the share of its pixels predicted as its side and
    ``d_f`` the share predicted as its side with F in the right segment bin. Returns one dict per
    non-empty bucket: its bounds, the number of hands, and both shares averaged over them.
    """
    rows = []
    for fr in frames:
        if len(fr["boxes"]) < 2:
            continue
        mask, corr, pred, pf = predict_crop(predict, fr, "roi", margin, width, height, rgbd)
        counts = {side: int((mask == side).sum()) for side in (1, 2)}
        for side in (1, 2):
            if counts[side] < 10:  # nothing of it left at this resolution
                continue
            on = mask == side
            hb, sb = bins[side]
            right_side = pred[on] == side
            same = segment_of(pf[on], hb, sb) == segment_of(corr[on], hb, sb)
            rows.append((counts[side] / max(counts.values()), right_side.mean(), (same & right_side).mean()))
    out = []
    for lo, hi in VISIBILITY_BUCKETS:
        r = [row for row in rows if lo <= row[0] < hi or (hi == 1.0 and row[0] == 1.0)]
        if r:
            out.append({"visible_share": [lo, hi], "hands": len(r),
                        "side": round(float(np.mean([v[1] for v in r])), 4),
                        "d_f": round(float(np.mean([v[2] for v in r])), 4)})
    return out


def main():
    """Parses arguments, evaluates both modes, prints JSON and checks the targets."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--onnx", required=True)
    p.add_argument("--data", required=True, help="held-out export (seed unseen in training)")
    p.add_argument("--roi-margin", type=float, default=0.2,
                   help="the node's roi_margin (its default: 0.2)")
    p.add_argument("--json", help="also write the figures here")
    p.add_argument("--by-visibility", action="store_true",
                   help="also the side and d(F) figures of two-hand frames per visible-share bucket")
    args = p.parse_args()
    frames = load_export(args.data)
    sess = ort.InferenceSession(args.onnx, providers=["CPUExecutionProvider"])
    inputs = sess.get_inputs()
    _, _, height, width = inputs[0].shape
    rgbd = any(i.name == "depth" for i in inputs)

    def predict(x, d):
        feed = {"image": x, **({"depth": d} if rgbd else {})}
        return sess.run(["logits", "correspondence"], feed)

    bins = label_bins(args.data)
    if args.by_visibility and not bins:
        p.error(f"--by-visibility needs the segment bins: {args.data}/manifest.json has no label_bins")
    results = [evaluate(predict, frames, m, args.roi_margin, width, height, rgbd, bins)
               for m in ("full", "roi")]
    for r in results:
        r["meets_targets"] = bool(
            r["mask_iou"] is not None and r["mask_iou"] >= 0.85
            and r["side_accuracy"] >= 0.95 and max(r["f_error_per_channel"]) <= 0.05
        )
        print(json.dumps(r))
    report = {"frames": len(frames), "results": results}
    if args.by_visibility:
        report["by_visibility"] = by_visibility(predict, frames, args.roi_margin, width, height, rgbd, bins)
        for b in report["by_visibility"]:
            print(json.dumps(b))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)


if __name__ == "__main__":
    main()
