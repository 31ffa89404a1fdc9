#!/usr/bin/env python3
"""A small convolutional `dense` detector for the `network` node's threading test.

The recipe's architecture (training/model.py, `DenseNet`) at 64x48 with narrow layers
(channels 8, 8, 16, 16) and seeded random weights: real convolutions, so tract's matrix-multiply
pool has work to split, in a file of about 80 KB. Written to
`detection/tests/fixtures/detector_conv_64x48.onnx` and used by
`detection/tests/network_detector.rs::inference_is_bit_identical_on_any_thread_count`.

Needs torch and onnx (the training venv: `training/requirements.txt`). Run from the repository
root: `python tools/make_conv_fixture.py`. Deterministic (torch seed 11).
"""
import os
import sys

import torch

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "training"))
from export import export  # noqa: E402
from model import DenseNet  # noqa: E402

OUT = os.path.join(os.path.dirname(__file__), "..", "detection", "tests", "fixtures", "detector_conv_64x48.onnx")


def main():
    torch.manual_seed(11)
    model = DenseNet(64, 48, channels=(8, 8, 16, 16))
    # Non-trivial batch-norm statistics, so the folded convolutions are not the raw weights.
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.1, 0.1)
            m.running_var.uniform_(0.5, 1.5)
    export(model.eval(), OUT)


if __name__ == "__main__":
    main()
