"""Video quality of plans against ground truth (design §5): PSNR and SSIM.

Both on frames in [0, 1]: PSNR = 10·log10(1 / MSE); SSIM with an 11×11 Gaussian window (σ = 1.5),
K1 = 0.01, K2 = 0.03 (Wang et al. 2004), averaged over channels, pixels and frames. LPIPS, CLIP- and
DINO-scores need pretrained weights and are not computed here (never faked). A bottom-layer module: the
models' held-out plan quality (``ise.models.quality``) and any evaluation code import it downwards.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F


def psnr(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-video PSNR (dB) of (b, ..., H, W) tensors in [0, 1]."""
    mse = ((pred.float() - target.float()) ** 2).flatten(1).mean(1)
    return 10 * torch.log10(1.0 / mse.clamp_min(1e-10))


def ssim(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-video SSIM of (b, t, c, H, W) tensors in [0, 1]."""
    b, t, c, h, w = pred.shape
    x, y = pred.float().reshape(b * t, c, h, w), target.float().reshape(b * t, c, h, w)
    k = torch.arange(11, dtype=torch.float32) - 5
    g = torch.exp(-(k**2) / (2 * 1.5**2))
    g = (g / g.sum())[:, None] * (g / g.sum())[None, :]
    win = g.expand(c, 1, 11, 11).contiguous()

    def blur(z):
        return F.conv2d(z, win, padding=5, groups=c)

    mx, my = blur(x), blur(y)
    sxx, syy, sxy = blur(x * x) - mx**2, blur(y * y) - my**2, blur(x * y) - mx * my
    c1, c2 = 0.01**2, 0.03**2
    s = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx**2 + my**2 + c1) * (sxx + syy + c2))
    return s.reshape(b, -1).mean(1)
