"""Super-resolution 32² → 128²: predicts a residual over the ×4 upsampled frames (design §4).

As the reference's ``UpsampleModel``: 3D convolutions over (c, t, h, w), an input conv, residual
blocks, two ×2 nearest upsamplings, an output conv, plus a residual bilinear ×4 upsampling of the input.
Deterministic (not a diffusion model). Video layout at the entry point: (b, t, c, h, w) in [−1, 1].
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import nn

from ise.models.conv import Conv3dAs2d


def _conv(ch_in: int, ch_out: int) -> Conv3dAs2d:
    # a Conv3d that runs a single plan (the planner's n = 1) as a 2D convolution: with these few channels
    # oneDNN's batch-1 Conv3d is 3-9x slower on AVX2 (ise.models.conv)
    return Conv3dAs2d(ch_in, ch_out, 3, padding=1)


class _Res(nn.Module):
    def __init__(self, ch_in: int, ch_out: int):
        super().__init__()
        self.n1, self.c1 = nn.GroupNorm(math.gcd(8, ch_in), ch_in), _conv(ch_in, ch_out)
        self.n2, self.c2 = nn.GroupNorm(math.gcd(8, ch_out), ch_out), _conv(ch_out, ch_out)
        self.skip = nn.Conv3d(ch_in, ch_out, 1) if ch_in != ch_out else nn.Identity()

    def forward(self, x):
        return self.skip(x) + self.c2(F.silu(self.n2(self.c1(F.silu(self.n1(x))))))


class Upsampler(nn.Module):
    def __init__(self, base_channels: int = 32, factor: int = 4):
        super().__init__()
        if factor != 4:
            raise ValueError("the upsampler is built for ×4 (32² → 128²)")
        c = base_channels
        self.inp = _conv(3, c)
        self.b0 = _Res(c, c)
        self.b1 = _Res(c, c // 2)
        self.b2 = _Res(c // 2, c // 4)
        self.out = _conv(c // 4, 3)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(b, t, 3, h, w) → (b, t, 3, 4h, 4w), clamped to [−1, 1]."""
        if x.ndim != 5 or x.shape[2] != 3:
            raise ValueError(f"expected (b, t, 3, h, w) videos, got {tuple(x.shape)}")
        b = x.shape[0]
        base = F.interpolate(rearrange(x, "b t c h w -> (b t) c h w"), scale_factor=4, mode="bilinear",
                             align_corners=False)
        h = self.b0(self.inp(rearrange(x, "b t c h w -> b c t h w")))
        h = self.b1(F.interpolate(h, scale_factor=(1, 2, 2), mode="nearest"))
        h = self.b2(F.interpolate(h, scale_factor=(1, 2, 2), mode="nearest"))
        res = rearrange(self.out(h), "b c t h w -> (b t) c h w")
        return rearrange((base + res).clamp(-1, 1), "(b t) c h w -> b t c h w", b=b)
