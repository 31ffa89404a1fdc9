#!/usr/bin/env python3
"""Writes the freely licensed photographs that scikit-image ships to a folder of PNGs, for
`sharpy synth export --photos DIR` (real textures on the synthetic scenes' walls, tables and
objects). Nothing is downloaded: the images are inside the scikit-image wheel. The folder gets a
LICENSES.txt naming each image's licence as scikit-image documents it. The images are not
committed to this repository; `training/data.sh` makes the folder.

Usage: python tools/export_photos.py OUT_DIR   (needs scikit-image: training/requirements.txt)
"""
import os
import sys

import numpy as np
from PIL import Image
from skimage import data

# name: licence, as the skimage.data docstrings state it.
PHOTOS = {
    "astronaut": "public domain (NASA)",
    "brick": "CC0 (CC0Textures, Bricks25)",
    "chelsea": "CC0 (Stefan van der Walt)",
    "coffee": "CC0 (Rachel Michetti)",
    "grass": "CC0 (CC0Textures)",
    "gravel": "CC0 (CC0Textures, Gravel04)",
    "rocket": "public domain (SpaceX)",
    "hubble_deep_field": "public domain (NASA)",
    "retina": "CC0 1.0 Universal",
}


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else None
    if not out:
        sys.exit(__doc__)
    os.makedirs(out, exist_ok=True)
    lines = []
    for name, licence in PHOTOS.items():
        img = np.asarray(getattr(data, name)())
        if img.ndim == 2:
            img = np.stack([img] * 3, -1)
        if img.dtype != np.uint8:
            img = (255 * (img.astype(np.float64) / max(float(img.max()), 1e-9))).astype(np.uint8)
        Image.fromarray(img[:, :, :3]).save(os.path.join(out, f"{name}.png"))
        lines.append(f"{name}.png: {licence}; from scikit-image's skimage.data")
    with open(os.path.join(out, "LICENSES.txt"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print(f"wrote {len(PHOTOS)} photographs to {out}")


if __name__ == "__main__":
    main()
