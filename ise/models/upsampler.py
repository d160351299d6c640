"""Super-resolution 32² → 128²: predicts a residual over the ×4 upsampled frames (SPEC §4).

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


class Conv3dAs2d(nn.Conv3d):
    """A 3×3×3 Conv3d (padding 1) that computes a single video (batch 1) as one 2D convolution over its
    frames, each with its neighbours' channels stacked: the same weights, state-dict keys and result
    (to float rounding, tested); batches of 2 or more go to Conv3d itself.

    With the upsampler's few channels (16 → 4 at 128²) oneDNN's Conv3d is pathologically slow at batch 1
    on an AVX2 CPU (one thread, 8 frames: the 8 → 4 layer at 128² 0.25 s, the 16 → 8 one at 64² 0.14 s,
    against 0.09 / 0.015 s this way), while at batch 2 it is fast (0.048 / 0.024 s; this way 0.126 /
    0.034 s). The planner upsamples one plan for avdc and every first attempt, two for ours."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, t, h, w = x.shape
        if b > 1:
            return super().forward(x)
        kt = self.kernel_size[0]
        xp = F.pad(x, (0, 0, 0, 0, 1, 1))
        stacked = torch.cat([xp[:, :, i : i + t] for i in range(kt)], dim=1)  # (b, kt·c, t, h, w), tap-major
        stacked = stacked.transpose(1, 2).reshape(b * t, kt * c, h, w)
        weight = self.weight.transpose(1, 2).reshape(self.out_channels, kt * c, *self.kernel_size[1:])
        y = F.conv2d(stacked, weight, self.bias, padding=self.padding[1:])
        return y.reshape(b, t, self.out_channels, h, w).transpose(1, 2)


def _conv(ch_in: int, ch_out: int) -> Conv3dAs2d:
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
