"""Reads a `sharpy synth export` folder and serves training samples for the dense detector.

An export folder holds ``manifest.json`` plus ``color/*.png`` (RGB8), ``mask/*.png`` (0 background,
1 left, 2 right), ``correspondence/*.png`` (RGB16, F = value / 65535) and ``depth/*.png`` (16-bit
millimetres, 0 = no measurement; the RGB-D model's second input). Paths in the manifest are
relative to the manifest. The first load writes the frames as one ``.npy`` per field into
``cache/`` beside the manifest; later loads memory-map them, so two training processes on the same
data share one copy in memory.

Each sample is a random crop of a frame (aspect kept at the network's W:H), resized to the network
input, with photometric augmentation on the colour only:

* crop: scale in ``[min_scale, 1]`` of the frame, biased (with probability ``hand_crop_p``) to be
  centred near a visible hand, which imitates the ``network`` node's ROI crop (previous boxes
  grown by ``roi_margin`` of the hand's size) as well as the full-frame first frame;
* colour jitter (brightness, contrast, saturation, per-channel gain), Gaussian blur, Gaussian noise;
* horizontal flips that swap the left/right labels (exact: see ``DenseDataset``).

Colour is resampled exactly like the node (bilinear, half-pixel, no antialiasing, OpenCV);
mask and F with nearest neighbour so that F is never blended with the background at the hand's
border.

Returned tensors (numpy float32 / int64): ``image`` [3,H,W] in [0,1] (no mean/std normalisation,
the ONNX contract), ``depth`` [1,H,W] (:func:`depth_plane`), ``mask`` [H,W] in {0,1,2}, ``corr``
[3,H,W] in [0,1].
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import cv2
import numpy as np
from PIL import Image


FIELDS = ("color", "mask", "corr", "depth")


def load_export(folder: str, max_frames: int | None = None):
    """Loads every frame of an export (memory-mapped from its ``cache/``, made on first use).

    Returns a list of dicts with ``color`` (uint8 HxWx3), ``mask`` (uint8 HxW), ``corr`` (uint16
    HxWx3), ``depth`` (uint16 HxW, mm) and ``boxes`` (list of [x0, y0, x1, y1] of the visible
    hands).
    """
    with open(os.path.join(folder, "manifest.json")) as f:
        manifest = json.load(f)
    scale = float(manifest.get("correspondence_scale", 65535))
    entries = manifest["frames"]
    cache = os.path.join(folder, "cache")
    paths = {k: os.path.join(cache, f"{k}.npy") for k in FIELDS}
    if not all(os.path.exists(p) for p in paths.values()):
        os.makedirs(cache, exist_ok=True)
        arrays = {k: [] for k in FIELDS}
        for entry in entries:
            arrays["color"].append(np.asarray(Image.open(os.path.join(folder, entry["color"])).convert("RGB")))
            arrays["mask"].append(np.asarray(Image.open(os.path.join(folder, entry["mask"]))).astype(np.uint8))
            arrays["corr"].append(read_png16_rgb(os.path.join(folder, entry["correspondence"])))
            arrays["depth"].append(read_png16(os.path.join(folder, entry["depth"])))
        for k in FIELDS:
            np.save(paths[k] + ".tmp.npy", np.stack(arrays[k]))
            os.replace(paths[k] + ".tmp.npy", paths[k])
    data = {k: np.load(paths[k], mmap_mode="r") for k in FIELDS}
    frames = []
    for i, entry in enumerate(entries[:max_frames]):
        fr = {k: data[k][i] for k in FIELDS}
        fr["boxes"] = [h["bbox"] for h in entry["hands"] if h.get("bbox")]
        fr["corr_scale"] = scale
        frames.append(fr)
    return frames


def read_png16(path: str) -> np.ndarray:
    """Reads a 16-bit single-channel PNG (the depth images) as uint16 HxW."""
    img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if img is None or img.dtype != np.uint16 or img.ndim != 2:
        raise ValueError(f"{path}: not a 16-bit single-channel PNG")
    return img


# RGB-D contract: the depth plane is (z - median z) / DEPTH_SCALE_M, clipped to ±DEPTH_CLIP.
DEPTH_SCALE_M = 0.25
DEPTH_CLIP = 4.0


def depth_plane(depth_mm: np.ndarray) -> np.ndarray:
    """The RGB-D model's ``depth`` input from the depth of the network input (mm, 0 = none).

    (z − z̃) / 0.25 m clipped to [−4, 4], where z is in metres and z̃ is the upper median of the
    measured depths of the input (element n // 2 of the n sorted values); 0 where there is no
    measurement (and everywhere when none is). Relative depth makes the input independent of
    how far the scene is; the node computes exactly this (`network` node, RGB-D contract).
    """
    z = depth_mm.astype(np.float32) * np.float32(0.001)
    valid = depth_mm > 0
    out = np.zeros(z.shape, np.float32)
    if valid.any():
        v = z[valid]
        med = np.partition(v, v.size // 2)[v.size // 2]
        out[valid] = np.clip((z[valid] - med) / np.float32(DEPTH_SCALE_M), -DEPTH_CLIP, DEPTH_CLIP)
    return out


def read_png16_rgb(path: str) -> np.ndarray:
    """Reads a 16-bit RGB PNG as uint16 HxWx3 (values 0..65535).

    Uses OpenCV when it is installed (exact 16 bits). Pillow cannot hold 16-bit RGB images and
    keeps only the high byte; the fallback rescales that by 257, so F is then quantised to 1/255
    (error <= 0.004, well under the 0.05 target, but prefer OpenCV).
    """
    try:
        import cv2  # type: ignore

        img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
        if img is not None and img.dtype == np.uint16 and img.ndim == 3:
            return np.ascontiguousarray(img[:, :, ::-1])  # BGR -> RGB
    except ImportError:
        pass
    return np.asarray(Image.open(path).convert("RGB")).astype(np.uint16) * 257


@dataclass
class AugmentConfig:
    """Augmentation strengths (all sampled uniformly per sample)."""

    min_scale: float = 0.35
    hand_crop_p: float = 0.6
    brightness: float = 0.3
    contrast: float = 0.3
    saturation: float = 0.3
    gain: float = 0.1
    blur_p: float = 0.3
    blur_max: float = 1.2
    noise_max: float = 0.04
    depth_drop_p: float = 0.3


class DenseDataset:
    """Random-crop dataset over loaded export frames (indexable, length = number of frames).

    ``augment=False`` gives the deterministic full-frame resize used by evaluation. ``flip_p`` is
    the probability of a horizontal flip: the left model is the exact mirror image of the right one
    and the correspondence colouring c(v) is mirror-invariant (hue is signed towards the thumb,
    saturation is a distance, value uses the normal's thin-axis component), so a flipped right hand
    IS a left hand with the same F values: the image and maps are flipped and labels 1 ↔ 2
    swapped. This doubles the data for the left/right decision and removes the position cue
    (two-hand frames put the left hand on the image's right), so the side has to come from the
    hand's chirality.
    """

    def __init__(self, frames, width: int, height: int, augment: bool = True,
                 cfg: AugmentConfig | None = None, seed: int = 0, flip_p: float = 0.5):
        self.frames = frames
        self.width = width
        self.height = height
        self.augment = augment
        self.cfg = cfg or AugmentConfig()
        self.flip_p = flip_p
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return len(self.frames)

    def _crop_box(self, fr):
        """Chooses a crop [x0, y0, x1, y1] (float, frame pixels) with the network's aspect."""
        h, w = fr["mask"].shape
        if not self.augment:
            return 0.0, 0.0, float(w), float(h)
        rng, cfg = self.rng, self.cfg
        aspect = self.width / self.height
        s = rng.uniform(cfg.min_scale, 1.0)
        cw = min(w, h * aspect) * s
        ch = cw / aspect
        if fr["boxes"] and rng.random() < cfg.hand_crop_p:
            b = fr["boxes"][rng.integers(len(fr["boxes"]))]
            cx = (b[0] + b[2]) / 2 + rng.normal(0, cw * 0.15)
            cy = (b[1] + b[3]) / 2 + rng.normal(0, ch * 0.15)
        else:
            cx = rng.uniform(cw / 2, w - cw / 2)
            cy = rng.uniform(ch / 2, h - ch / 2)
        x0 = float(np.clip(cx - cw / 2, 0, w - cw))
        y0 = float(np.clip(cy - ch / 2, 0, h - ch))
        return x0, y0, x0 + cw, y0 + ch

    def _photometric(self, img: np.ndarray) -> np.ndarray:
        """Colour jitter, blur and noise on a float32 HxWx3 image in [0,1] (vectorised, cv2)."""
        rng, cfg = self.rng, self.cfg
        img = img * np.float32(rng.uniform(1 - cfg.brightness, 1 + cfg.brightness))
        mean = img.mean()
        img = (img - mean) * np.float32(rng.uniform(1 - cfg.contrast, 1 + cfg.contrast)) + mean
        grey = img.mean(axis=2, keepdims=True)
        img = (img - grey) * np.float32(rng.uniform(1 - cfg.saturation, 1 + cfg.saturation)) + grey
        img = img * rng.uniform(1 - cfg.gain, 1 + cfg.gain, size=(1, 1, 3)).astype(np.float32)
        np.clip(img, 0, 1, out=img)
        if rng.random() < cfg.blur_p:
            img = cv2.GaussianBlur(img, (0, 0), float(rng.uniform(0.3, cfg.blur_max)))
        sigma = rng.uniform(0, cfg.noise_max)
        img = img + rng.standard_normal(img.shape, dtype=np.float32) * np.float32(sigma)
        return np.clip(img, 0, 1)

    def __getitem__(self, i: int):
        fr = self.frames[i]
        box = self._crop_box(fr)
        img, mask, corr, depth = resample(fr, box, self.width, self.height)
        if self.augment:
            img = self._photometric(img)
            depth = self._depth_dropout(depth)
            if self.rng.random() < self.flip_p:
                img, mask, corr, depth = img[:, ::-1], mask[:, ::-1], corr[:, ::-1], depth[:, ::-1]
                mask = np.choose(mask, np.array([0, 2, 1], dtype=mask.dtype))
        return (np.ascontiguousarray(img.transpose(2, 0, 1)),
                np.ascontiguousarray(depth_plane(depth)[None]),
                mask.astype(np.int64),
                np.ascontiguousarray(corr.transpose(2, 0, 1)))

    def _depth_dropout(self, depth: np.ndarray) -> np.ndarray:
        """Blocks of missing depth (real sensors lose depth at edges and dark or shiny surfaces)."""
        rng, cfg = self.rng, self.cfg
        if rng.random() >= cfg.depth_drop_p:
            return depth
        depth = depth.copy()
        h, w = depth.shape
        for _ in range(int(rng.integers(1, 6))):
            bw, bh = int(rng.integers(2, w // 6)), int(rng.integers(2, h // 6))
            x, y = int(rng.integers(0, w - bw)), int(rng.integers(0, h - bh))
            depth[y : y + bh, x : x + bw] = 0
        return depth


def resample(fr, box, width: int, height: int):
    """Crop ``box`` of a frame resized to ``width × height``: colour float32 HxWx3 in [0,1], bilinear
    with half-pixel centres and no antialiasing (exactly the `network` node's ``crop_resize``);
    mask (uint8 HxW), F (float32 HxWx3) and depth (uint16 HxW, mm) by nearest neighbour (pixel
    floor((i + 0.5)·s + x0), clamped; the node's depth resampling), so F is never blended with the
    background at the hand's border and depth never across an edge."""
    h, w = fr["mask"].shape
    sx, sy = (box[2] - box[0]) / width, (box[3] - box[1]) / height
    # dst (i, j) -> src (x0 + (i + 0.5)·sx − 0.5, …), clamped at the border like the node.
    m = np.array([[sx, 0, box[0] + 0.5 * sx - 0.5], [0, sy, box[1] + 0.5 * sy - 0.5]])
    color = cv2.warpAffine(np.ascontiguousarray(fr["color"]), m, (width, height), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                           borderMode=cv2.BORDER_REPLICATE)
    xs = np.clip(((np.arange(width) + 0.5) * sx + box[0]).astype(np.int64), 0, w - 1)
    ys = np.clip(((np.arange(height) + 0.5) * sy + box[1]).astype(np.int64), 0, h - 1)
    mask = fr["mask"][ys][:, xs]
    corr = fr["corr"][ys][:, xs].astype(np.float32) * np.float32(1.0 / fr["corr_scale"])
    depth = fr["depth"][ys][:, xs]
    return color.astype(np.float32) * np.float32(1.0 / 255), mask, corr, depth


def batches(ds: DenseDataset, batch_size: int, rng: np.random.Generator):
    """Yields shuffled (image, depth, mask, corr) numpy batches for one epoch."""
    order = rng.permutation(len(ds))
    for k in range(0, len(order) - batch_size + 1, batch_size):
        items = [ds[int(j)] for j in order[k : k + batch_size]]
        yield tuple(np.stack(x) for x in zip(*items))
