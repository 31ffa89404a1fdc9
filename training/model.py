"""A small encoder–decoder for sharpy's `dense` detector layout, sized for tract on 2 CPU cores.

Contract (see training/README.md): input ``image`` [1,3,H,W] RGB in [0,1] (no mean/std
normalisation) and, for the RGB-D variant, ``depth`` [1,1,H,W] (``dataset.depth_plane``); outputs ``logits`` [1,3,H,W] (background / left / right, before softmax) and
``correspondence`` [1,3,H,W] in [0,1] (sigmoid).

Design for tract (see the project's DESIGN.md) and for training on CPU:

* only plain 3×3 / 1×1 convolutions (no depthwise or grouped convolutions), BatchNorm (folded at
  export), ReLU, stride-2 downsampling;
* an FPN-style decoder: each level adds a 1×1-projected, bilinearly upsampled coarser map to the
  encoder's skip and runs one 3×3 convolution, so the expensive high-resolution layers stay narrow
  (≈ 0.12 GMAC at 160×120, half of a concatenating U-Net of the same widths);
* a global-context branch at the bottleneck (GlobalAveragePool → 1×1 conv → ReLU, broadcast-added):
  left vs right is a property of the whole hand (its chirality), so every bottleneck cell gets a
  summary of the entire input;
* heads at 1/2 resolution, bilinearly resized to the input size. Upsampling sizes are taken from
  the skip tensors, so the exported graph (fixed input shape) folds them to constants.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F


def conv_bn(cin: int, cout: int, stride: int = 1, k: int = 3) -> nn.Sequential:
    """k×k convolution (same padding) + BatchNorm + ReLU."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, k, stride=stride, padding=k // 2, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class DenseNet(nn.Module):
    """Encoder (1/2 … 1/16) + global context + FPN decoder back to 1/2, heads resized to the input.

    ``width`` and ``height`` are the export size (the network itself is fully convolutional, so it
    also trains on other crop sizes); ``channels`` are the encoder widths at 1/2 … 1/16; ``rgbd``
    adds the depth plane as a fourth input channel (concatenated before the first convolution).
    """

    def __init__(self, width: int = 160, height: int = 120, channels=(16, 32, 64, 128),
                 rgbd: bool = False):
        super().__init__()
        self.width, self.height, self.rgbd = width, height, rgbd
        c1, c2, c3, c4 = channels
        self.enc1 = nn.Sequential(conv_bn(4 if rgbd else 3, c1, 2), conv_bn(c1, c1))
        self.enc2 = nn.Sequential(conv_bn(c1, c2, 2), conv_bn(c2, c2))
        self.enc3 = nn.Sequential(conv_bn(c2, c3, 2), conv_bn(c3, c3))
        self.enc4 = nn.Sequential(conv_bn(c3, c4, 2), conv_bn(c4, c4), conv_bn(c4, c4))
        self.ctx = nn.Sequential(nn.Conv2d(c4, c4, 1), nn.ReLU(inplace=True))
        self.lat3 = nn.Conv2d(c4, c3, 1)
        self.dec3 = conv_bn(c3, c3)
        self.lat2 = nn.Conv2d(c3, c2, 1)
        self.dec2 = conv_bn(c2, c2)
        self.lat1 = nn.Conv2d(c2, c1, 1)
        self.dec1 = nn.Sequential(conv_bn(c1, c1), conv_bn(c1, c1))
        self.head_logits = nn.Conv2d(c1, 3, 1)
        self.head_corr = nn.Conv2d(c1, 3, 1)

    #: Whether an exact doubling is written as shifts and weighted sums (export.py sets it): the
    #: same bilinear values, but tract runs ONNX Resize element by element, several times slower.
    exact_doubling = False

    def _up(self, x: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
        """Bilinear resize to ``like``'s spatial size (half-pixel centres, edges clamped)."""
        h, w = like.shape[-2:]
        if self.exact_doubling and (h, w) == (2 * x.shape[-2], 2 * x.shape[-1]):
            return double(double(x, -1), -2)
        return F.interpolate(x, size=(h, w), mode="bilinear", align_corners=False)

    def forward(self, image: torch.Tensor, depth: torch.Tensor | None = None):
        """Returns (logits [N,3,H,W], correspondence [N,3,H,W] in [0,1]); ``depth`` [N,1,H,W] is
        required by (and only used by) the RGB-D variant."""
        e1 = self.enc1(torch.cat([image, depth], 1) if self.rgbd else image)
        e2 = self.enc2(e1)
        e3 = self.enc3(e2)
        e4 = self.enc4(e3)
        e4 = e4 + self.ctx(F.adaptive_avg_pool2d(e4, 1))
        d3 = self.dec3(e3 + self._up(self.lat3(e4), e3))
        d2 = self.dec2(e2 + self._up(self.lat2(d3), e2))
        d1 = self.dec1(e1 + self._up(self.lat1(d2), e1))
        logits = self._up(self.head_logits(d1), image)
        corr = torch.sigmoid(self._up(self.head_corr(d1), image))
        return logits, corr


def double(x: torch.Tensor, dim: int) -> torch.Tensor:
    """Bilinear ×2 along ``dim`` with half-pixel centres and clamped edges, as F.interpolate
    (align_corners=False): out[2k] = ¾·x[k] + ¼·x[k−1], out[2k+1] = ¾·x[k] + ¼·x[k+1], with x[−1]
    and x[n] read as x[0] and x[n−1]."""
    n = x.shape[dim]
    first, last = x.narrow(dim, 0, 1), x.narrow(dim, n - 1, 1)
    before = torch.cat([first, x.narrow(dim, 0, n - 1)], dim)
    after = torch.cat([x.narrow(dim, 1, n - 1), last], dim)
    even, odd = 0.75 * x + 0.25 * before, 0.75 * x + 0.25 * after
    d = dim % x.dim()
    shape = list(x.shape)
    shape[d] = 2 * n
    return torch.stack([even, odd], d + 1).reshape(shape)


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
