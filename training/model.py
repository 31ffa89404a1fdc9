"""A small encoder–decoder for sharpy's `dense` detector layout, sized for tract on 2 CPU cores.

Contract (see the repository README / issue 7): input ``image`` [1,3,H,W] RGB in [0,1] (no mean/std
normalisation); outputs ``logits`` [1,3,H,W] (background / left / right, before softmax) and
``correspondence`` [1,3,H,W] in [0,1] (sigmoid).

Design for tract (see /work/shared/DESIGN.md): only plain 3×3 convolutions (no depthwise or grouped
convolutions), BatchNorm (folded by tract's optimiser), ReLU, stride-2 downsampling, bilinear
``Resize`` upsampling with sizes fixed at construction (so the exported graph holds constants, no
Shape ops), and skip connections by concatenation. The heads run at 1/2 resolution and are resized
bilinearly to full resolution, which keeps the cost near 0.4 GMAC at 160×120.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F


def conv_bn(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    """3×3 convolution (padding 1) + BatchNorm + ReLU."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


def down(n: int) -> int:
    """Output length of a stride-2, padding-1, kernel-3 convolution over length ``n``."""
    return (n - 1) // 2 + 1


class DenseNet(nn.Module):
    """Encoder (1/2 … 1/16) + decoder with skips back to 1/2, heads resized to full resolution.

    ``width`` and ``height`` fix the input size (the upsampling sizes are constants);
    ``channels`` are the encoder widths at 1/2, 1/4, 1/8 and 1/16.
    """

    def __init__(self, width: int = 160, height: int = 120, channels=(16, 32, 64, 128)):
        super().__init__()
        self.width, self.height = width, height
        c1, c2, c3, c4 = channels
        h1, w1 = down(height), down(width)
        h2, w2 = down(h1), down(w1)
        h3, w3 = down(h2), down(w2)
        self.sizes = {1: (h1, w1), 2: (h2, w2), 3: (h3, w3)}
        self.enc1 = nn.Sequential(conv_bn(3, c1, 2), conv_bn(c1, c1))
        self.enc2 = nn.Sequential(conv_bn(c1, c2, 2), conv_bn(c2, c2))
        self.enc3 = nn.Sequential(conv_bn(c2, c3, 2), conv_bn(c3, c3))
        self.enc4 = nn.Sequential(conv_bn(c3, c4, 2), conv_bn(c4, c4), conv_bn(c4, c4))
        self.dec3 = conv_bn(c4 + c3, c3)
        self.dec2 = conv_bn(c3 + c2, c2)
        self.dec1 = nn.Sequential(conv_bn(c2 + c1, 24), conv_bn(24, 24))
        self.head_logits = nn.Conv2d(24, 3, 1)
        self.head_corr = nn.Conv2d(24, 3, 1)

    @staticmethod
    def _up(x: torch.Tensor, size) -> torch.Tensor:
        """Bilinear resize to a constant size (exported as ONNX Resize, half-pixel)."""
        return F.interpolate(x, size=size, mode="bilinear", align_corners=False)

    def forward(self, image: torch.Tensor):
        """Returns (logits [N,3,H,W], correspondence [N,3,H,W] in [0,1])."""
        e1 = self.enc1(image)
        e2 = self.enc2(e1)
        e3 = self.enc3(e2)
        e4 = self.enc4(e3)
        d3 = self.dec3(torch.cat([self._up(e4, self.sizes[3]), e3], 1))
        d2 = self.dec2(torch.cat([self._up(d3, self.sizes[2]), e2], 1))
        d1 = self.dec1(torch.cat([self._up(d2, self.sizes[1]), e1], 1))
        full = (self.height, self.width)
        logits = self._up(self.head_logits(d1), full)
        corr = torch.sigmoid(self._up(self.head_corr(d1), full))
        return logits, corr


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
