"""Frames-as-channels 2D U-Net (diffusers ``UNet2DModel``) with a direct conditioning path.

The same contract as :class:`ise.models.unet.VideoUNet` (videos (b, t, c, h, w) in [−1, 1], v for the
t = 7 future frames), built differently: the 7 noisy future frames and the clean first frame are
stacked on channels, ``(7 + 1) · 3 = 24`` input channels, and one 2D U-Net predicts the 21 channels of
v at once, so every layer sees the whole plan and decides where the contact goes once, not per frame.

Conditioning is one vector added to the timestep embedding (diffusers' ``class_embed_type="identity"``),
which every residual block projects into its own scale and shift:

    c = E_task[task] + (W_s · e  if e is given and kept, else  n_null) + E_mode[mode]

There are no pooled tokens: the state reaches every block through one linear map, as in a synthetic
check outside this repository (a toy task where this path learned to place a contact from a clean
embedding on the 2-core CPU; docs/results.md records what the path did on the suite). The task and mode tables start small (N(0, 0.02²)) so that,
at initialisation, the conditioning vector is not dominated by two random lookups (in the 3D U-Net's
mean-pooled tokens the N(0, 1) task and mode tokens had 20× the norm of the state's change).

**Guide video** (``cfg.guide``, the ``pixels`` encoder only, :mod:`ise.models.guide`): the state
decoded back into the 8-frame video it encodes, stacked as 8 · 3 more input channels.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from einops import rearrange
from torch import nn

from ise.models import check_network_inputs
from ise.models.guide import StateGuide


class FramesUNet(nn.Module):
    """v-prediction network: (x_t, first frame, t, task, state, mode) → v for the future frames."""

    def __init__(self, cfg):
        super().__init__()
        from diffusers import UNet2DModel

        self.cfg = cfg
        chans = tuple(cfg.base_channels * m for m in cfg.channel_mult)
        levels = range(len(chans))
        down = tuple("AttnDownBlock2D" if i in cfg.attention_levels else "DownBlock2D" for i in levels)
        up = tuple("AttnUpBlock2D" if i in cfg.attention_levels else "UpBlock2D" for i in reversed(levels))
        guide_ch = (cfg.frames + 1) * cfg.channels if cfg.guide else 0
        # diffusers reads attention_head_dim as the width of one head: at least one head per level
        head_dim = min([cfg.head_dim] + [chans[i] for i in levels if i in cfg.attention_levels])
        self.unet = UNet2DModel(
            in_channels=(cfg.frames + 1) * cfg.channels + guide_ch, out_channels=cfg.frames * cfg.channels,
            block_out_channels=chans, layers_per_block=cfg.num_res_blocks, down_block_types=down,
            up_block_types=up, class_embed_type="identity", attention_head_dim=head_dim,
            norm_num_groups=math.gcd(*chans, 32), dropout=cfg.dropout,
            resnet_time_scale_shift=cfg.time_shift)
        emb_dim = 4 * chans[0]  # diffusers' timestep-embedding width
        self.task = nn.Embedding(cfg.n_tasks, emb_dim)
        self.mode = nn.Embedding(3, emb_dim)
        nn.init.normal_(self.task.weight, std=0.02)
        nn.init.normal_(self.mode.weight, std=0.02)
        self.state = nn.Linear(cfg.state_dim, emb_dim)
        self.null_state = nn.Parameter(torch.zeros(emb_dim))
        self.guide = StateGuide(cfg.n_tasks, cfg.state_dim, cfg.frames + 1, cfg.guide_size, cfg.channels) \
            if cfg.guide else None

    def set_guide_basis(self, task: int, mean: np.ndarray, components: np.ndarray, scale: float) -> None:
        """See :meth:`ise.models.guide.StateGuide.set_basis`."""
        if self.guide is None:
            raise ValueError("this network was built without a guide video (cfg.guide is false)")
        self.guide.set_basis(task, mean, components, scale)

    def condition(self, task: torch.Tensor, state: torch.Tensor | None, state_mask: torch.Tensor | None,
                  mode: torch.Tensor) -> torch.Tensor:
        """The conditioning vector c (b, emb_dim) of the module docstring."""
        null = self.null_state.expand(task.shape[0], -1)
        if state is None:
            s = null
        else:
            s = self.state(state)
            if state_mask is not None:
                s = torch.where(state_mask[:, None], s, null.to(s.dtype))
        return self.task(task) + s + self.mode(mode)

    def forward(self, x_t: torch.Tensor, first: torch.Tensor, t: torch.Tensor, task: torch.Tensor,
                state: torch.Tensor | None = None, state_mask: torch.Tensor | None = None,
                mode: torch.Tensor | None = None) -> torch.Tensor:
        """Args as :meth:`ise.models.unet.VideoUNet.forward`. Returns v (b, T, c, h, w)."""
        b, n, c, h, w = x_t.shape
        mode = check_network_inputs(self.cfg.frames, self.cfg.channels, len(self.cfg.channel_mult), x_t, first, mode)
        cond = self.condition(task, state, state_mask, mode)
        x = torch.cat([rearrange(x_t, "b t c h w -> b (t c) h w"), first], dim=1)
        if self.guide is not None:
            g = self.guide(task, state, state_mask, (h, w))
            x = torch.cat([x, rearrange(g, "b t c h w -> b (t c) h w").to(x.dtype)], dim=1)
        v = self.unet(x, t, class_labels=cond).sample
        return rearrange(v, "b (t c) h w -> b t c h w", t=n, c=c)
