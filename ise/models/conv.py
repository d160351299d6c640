"""Convolutions over (b, c, t, h, w) videos that run fast on CPUs without AVX-512 (same weights, same results).

oneDNN's Conv3d is pathologically slow at batch 1 on an AVX2 CPU: measured on one thread, 8 frames, a
(1, 3, 3) 24-channel layer at 32² takes 13 ms against 1.1 ms as a 2D convolution over the frames, and the
upsampler's 8 → 4-channel 3×3×3 layer at 128² 0.25 s against 0.09 s. Batch 1 is what the planner runs
for one plan (avdc, every first attempt) and for refinement. :class:`Conv3dAs2d` computes a single video
as one 2D convolution over its frames (each with its temporal neighbours' channels stacked) and leaves
batches to Conv3d. :class:`TemporalConv` computes a (k, 1, 1) convolution as a (k, 1) 2D one over
(t, h·w), 2× faster than Conv3d in training too (24 channels at 32², batch 8, forward + backward).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class Conv3dAs2d(nn.Conv3d):
    """A Conv3d (stride 1 and no dilation over time) that computes batch 1 as a 2D convolution: the same
    parameters and state-dict keys, the same result to float rounding (tested); batches ≥ 2 go to Conv3d."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[0] > 1 or self.stride[0] != 1 or self.dilation[0] != 1 or self.groups != 1 \
                or isinstance(self.padding, str):
            return super().forward(x)
        _, c, t, h, w = x.shape
        kt, pt = self.kernel_size[0], self.padding[0]
        xp = F.pad(x, (0, 0, 0, 0, pt, pt)) if pt else x
        t_out = t + 2 * pt - kt + 1
        stacked = torch.cat([xp[:, :, i : i + t_out] for i in range(kt)], dim=1) if kt > 1 else xp
        stacked = stacked[0].transpose(0, 1)  # (t_out, kt·c, h, w), channels tap-major
        weight = self.weight.transpose(1, 2).reshape(self.out_channels, kt * c, *self.kernel_size[1:])
        y = F.conv2d(stacked, weight, self.bias, stride=self.stride[1:], padding=self.padding[1:],
                     dilation=self.dilation[1:])
        return y.transpose(0, 1)[None]


class TemporalConv(nn.Conv3d):
    """A (k, 1, 1) Conv3d (stride 1) computed as a (k, 1) Conv2d over (t, h·w): the same parameters and
    state-dict keys, the same result to float rounding (tested)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, _, t, h, w = x.shape
        y = F.conv2d(x.reshape(b, -1, t, h * w), self.weight[..., 0], self.bias, padding=(self.padding[0], 0))
        return y.reshape(b, self.out_channels, y.shape[2], h, w)
