"""First-frame-conditioned 3D U-Net over (b, t, c, h, w) videos (design §4; guided-diffusion style).

Layout: videos are float (b, t, c, h, w) in [−1, 1] at the public entry point; internally (b, c, t, h, w)
for Conv3d. The network predicts v for the t = 7 future frames given the noisy frames concatenated on
channels with the first frame (repeated over time), the diffusion timestep and a conditioning vector.

Conditioning (design §4): three tokens — a learned per-task token, one state-embedding token (a linear
projection of the object's canonical embedding, or a learned null token where there is none or it is
dropped) and a mode token (plan / identify / null) — are pooled (mean, then an MLP) and added to the
timestep embedding, as the reference adds its Perceiver-pooled tokens. Convolutions are 3×3×3 (they mix
time); down/upsampling is spatial only; attention is spatial, per frame, at the chosen resolutions.
"""

from __future__ import annotations

import dataclasses
import math

import torch
import torch.nn.functional as F
from einops import rearrange
from torch import nn

from ise.models import check_network_inputs
from ise.models.conv import Conv3dAs2d, TemporalConv
from ise.models.guide import StateGuide


@dataclasses.dataclass(frozen=True)
class UNetConfig:
    """Sizes of the network. ``paper()``: design §4 (≈125M parameters with a 6144-d state)."""

    base_channels: int = 32
    channel_mult: tuple[int, ...] = (1, 2, 2)
    num_res_blocks: int = 1
    attention_levels: tuple[int, ...] = (2,)  # level indices (0 = full resolution) with attention
    head_dim: int = 32
    n_tasks: int = 5
    state_dim: int = 6144
    cond_dim: int = 512
    frames: int = 7
    channels: int = 3
    dropout: float = 0.0
    state_skip: bool = False
    """Also add a zero-initialised linear projection of the state straight to the time embedding,
    beside the pooled tokens (see ``VideoUNet``)."""
    network: str = "unet3d"
    """``unet3d``: :class:`VideoUNet` (3×3×3 convolutions, pooled tokens); ``frames2d``:
    :class:`ise.models.frames2d.FramesUNet` (frames stacked on channels, direct conditioning)."""
    time_shift: str = "default"
    """frames2d only: how each block applies the time + conditioning embedding, diffusers'
    ``resnet_time_scale_shift`` (``default``: a shift; ``scale_shift``: scale and shift)."""
    guide: bool = False
    """Also feed the state decoded into a video through the task's PCA basis as input channels
    (``ise.models.guide``; needs the ``pixels`` encoder and the ``pca`` state)."""
    guide_size: int = 16
    """Side of the pixels encoder's frames that the guide decodes to (``ise.encoders.pixels.GRID``)."""
    conv: str = "3d"
    """How the residual blocks convolve: ``3d`` (3×3×3) or ``2+1d`` (a 3×3 spatial convolution per frame,
    then a 3-tap temporal one per pixel: :class:`SpaceTimeConv`, 12 of the 27 taps' work)."""

    @staticmethod
    def paper(state_dim: int = 6144, n_tasks: int = 5) -> "UNetConfig":
        # base 128, mult (1, 2, 3, 4), 2 res blocks, attention at downsample factors 2, 4, 8
        return UNetConfig(128, (1, 2, 3, 4), 2, (1, 2, 3), 32, n_tasks, state_dim, 512)


NETWORKS = ("unet3d", "frames2d")
CONVS = ("3d", "2+1d")


def make_network(cfg: UNetConfig) -> nn.Module:
    """The v-prediction network ``cfg.network`` (both take and return (b, t, c, h, w) videos)."""
    if cfg.network not in NETWORKS:
        raise ValueError(f"unknown network {cfg.network!r}: choose one of {list(NETWORKS)}")
    if cfg.network == "unet3d":
        return VideoUNet(cfg)
    if cfg.state_skip:
        raise ValueError("state_skip is a unet3d option: frames2d already feeds the state straight "
                         "to the timestep embedding")
    from ise.models.frames2d import FramesUNet

    return FramesUNet(cfg)


def timestep_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    """Sinusoidal embedding of (b,) timesteps → (b, dim) (Vaswani et al.; as in guided-diffusion)."""
    half = dim // 2
    freqs = torch.exp(-math.log(10_000) * torch.arange(half, device=t.device, dtype=torch.float32) / half)
    args = t.float()[:, None] * freqs[None]
    return torch.cat([torch.cos(args), torch.sin(args)], dim=-1)


def _norm(ch: int) -> nn.GroupNorm:
    return nn.GroupNorm(math.gcd(32, ch), ch)


class SpaceTimeConv(nn.Module):
    """A 3×3×3 convolution factorised into space and time (R(2+1)D, Tran et al. 2018, without the
    nonlinearity between): a (1, 3, 3) convolution over each frame, then a (3, 1, 1) one over each
    pixel's frames. 9 + 3 taps instead of 27; the temporal convolution starts as the identity, so the
    block starts as a per-frame 2D convolution and learns its mixing over time."""

    def __init__(self, ch_in: int, ch_out: int):
        super().__init__()
        self.spatial = Conv3dAs2d(ch_in, ch_out, (1, 3, 3), padding=(0, 1, 1))
        self.temporal = TemporalConv(ch_out, ch_out, (3, 1, 1), padding=(1, 0, 0))
        nn.init.zeros_(self.temporal.weight)
        nn.init.zeros_(self.temporal.bias)
        with torch.no_grad():
            self.temporal.weight[:, :, 1, 0, 0].copy_(torch.eye(ch_out))

    def zero_(self) -> None:
        """Make the output zero (a residual branch's last layer) while both factors still get gradients."""
        nn.init.zeros_(self.spatial.weight)
        nn.init.zeros_(self.spatial.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.temporal(self.spatial(x))


def _conv(ch_in: int, ch_out: int, conv: str) -> nn.Module:
    if conv not in CONVS:
        raise ValueError(f"unknown conv {conv!r}: choose one of {list(CONVS)}")
    return Conv3dAs2d(ch_in, ch_out, 3, padding=1) if conv == "3d" else SpaceTimeConv(ch_in, ch_out)


def _zero_output(conv: nn.Module) -> None:
    """Zero a residual branch's (or the network's) last convolution, 3-D or factorised."""
    if isinstance(conv, SpaceTimeConv):
        conv.zero_()
    else:
        nn.init.zeros_(conv.weight)
        nn.init.zeros_(conv.bias)


class ResBlock(nn.Module):
    """GN → SiLU → conv, FiLM from the embedding (scale-shift norm), GN → SiLU → conv, + skip. The convs
    are 3×3×3 or factorised (``conv``, :class:`SpaceTimeConv`)."""

    def __init__(self, ch_in: int, ch_out: int, emb_dim: int, dropout: float, conv: str = "3d"):
        super().__init__()
        self.norm1, self.conv1 = _norm(ch_in), _conv(ch_in, ch_out, conv)
        self.film = nn.Linear(emb_dim, 2 * ch_out)
        self.norm2, self.conv2 = _norm(ch_out), _conv(ch_out, ch_out, conv)
        self.drop = nn.Dropout(dropout)
        _zero_output(self.conv2)
        self.skip = nn.Conv3d(ch_in, ch_out, 1) if ch_in != ch_out else nn.Identity()

    def forward(self, x: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
        h = self.conv1(F.silu(self.norm1(x)))
        scale, shift = self.film(F.silu(emb))[:, :, None, None, None].chunk(2, dim=1)
        h = self.norm2(h) * (1 + scale) + shift
        h = self.conv2(self.drop(F.silu(h)))
        return self.skip(x) + h


class SpatialAttention(nn.Module):
    """Multi-head self-attention over the pixels of each frame separately."""

    def __init__(self, ch: int, head_dim: int):
        super().__init__()
        self.heads = max(1, ch // head_dim)
        self.norm, self.qkv, self.out = _norm(ch), nn.Linear(ch, 3 * ch), nn.Linear(ch, ch)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, t, h, w = x.shape
        y = rearrange(self.norm(x), "b c t h w -> (b t) (h w) c")
        q, k, v = rearrange(self.qkv(y), "n l (three heads d) -> three n heads l d", three=3, heads=self.heads)
        y = rearrange(F.scaled_dot_product_attention(q, k, v), "n heads l d -> n l (heads d)")
        return x + rearrange(self.out(y), "(b t) (h w) c -> b c t h w", b=b, t=t, h=h, w=w)


class Conditioner(nn.Module):
    """Task, state-embedding and mode tokens → one pooled conditioning vector (b, cond_dim)."""

    def __init__(self, n_tasks: int, state_dim: int, cond_dim: int):
        super().__init__()
        self.task = nn.Embedding(n_tasks, cond_dim)
        self.state = nn.Linear(state_dim, cond_dim)
        self.null_state = nn.Parameter(torch.randn(cond_dim) * 0.02)
        self.mode = nn.Sequential(nn.Embedding(3, cond_dim), nn.Linear(cond_dim, cond_dim))
        self.pool = nn.Sequential(nn.Linear(cond_dim, cond_dim), nn.SiLU(), nn.Linear(cond_dim, cond_dim))

    def forward(self, task: torch.Tensor, state: torch.Tensor | None, state_mask: torch.Tensor | None,
                mode: torch.Tensor) -> torch.Tensor:
        b = task.shape[0]
        null = self.null_state.expand(b, -1)
        if state is None:
            s = null
        else:
            s = self.state(state)
            if state_mask is not None:
                s = torch.where(state_mask[:, None], s, null.to(s.dtype))
        tokens = torch.stack([self.task(task), s, self.mode(mode)], dim=1)  # (b, 3, d)
        return self.pool(tokens.mean(dim=1))


class VideoUNet(nn.Module):
    """v-prediction network: (x_t, first frame, t, task, state, mode) → v for the future frames."""

    def __init__(self, cfg: UNetConfig):
        super().__init__()
        self.cfg = cfg
        ch0 = cfg.base_channels
        emb_dim = 4 * ch0
        self.time_mlp = nn.Sequential(nn.Linear(ch0, emb_dim), nn.SiLU(), nn.Linear(emb_dim, emb_dim))
        self.cond = Conditioner(cfg.n_tasks, cfg.state_dim, cfg.cond_dim)
        self.cond_proj = nn.Linear(cfg.cond_dim, emb_dim)
        # The state skip starts at zero, so the state cannot inject noise into every block's FiLM
        # before it is useful (the pooled path's randomly initialised state directions do, and the
        # network learns to shut them: measured on the default model, swapping the embedding for
        # the null token moved the pooled conditioning by 2 % and each block's FiLM by 1-2 %); it
        # grows only along the loss gradient (the zero-init of adaLN-Zero, Peebles & Xie 2023).
        self.state_skip = None
        if cfg.state_skip:
            self.state_skip = nn.Linear(cfg.state_dim, emb_dim)
            nn.init.zeros_(self.state_skip.weight)
            nn.init.zeros_(self.state_skip.bias)
        # guide video (cfg.guide, ise.models.guide): each future frame also sees the guide's frame at the
        # same time and the guide's first frame (where the embedding's scene started)
        self.guide = StateGuide(cfg.n_tasks, cfg.state_dim, cfg.frames + 1, cfg.guide_size, cfg.channels) \
            if cfg.guide else None
        # Conv3dAs2d: Conv3d, but a single video (the planner's batch 1) as a 2D convolution (ise.models.conv)
        self.inp = Conv3dAs2d((4 if cfg.guide else 2) * cfg.channels, ch0, 3, padding=1)
        self.down = nn.ModuleList()
        skips, ch = [ch0], ch0
        for level, mult in enumerate(cfg.channel_mult):
            for _ in range(cfg.num_res_blocks):
                blocks = [ResBlock(ch, ch0 * mult, emb_dim, cfg.dropout, cfg.conv)]
                ch = ch0 * mult
                if level in cfg.attention_levels:
                    blocks.append(SpatialAttention(ch, cfg.head_dim))
                self.down.append(nn.ModuleList(blocks))
                skips.append(ch)
            if level < len(cfg.channel_mult) - 1:
                self.down.append(nn.ModuleList([Conv3dAs2d(ch, ch, (1, 3, 3), stride=(1, 2, 2), padding=(0, 1, 1))]))
                skips.append(ch)
        self.mid = nn.ModuleList([ResBlock(ch, ch, emb_dim, cfg.dropout, cfg.conv), SpatialAttention(ch, cfg.head_dim),
                                  ResBlock(ch, ch, emb_dim, cfg.dropout, cfg.conv)])
        self.up = nn.ModuleList()
        for level, mult in reversed(list(enumerate(cfg.channel_mult))):
            for i in range(cfg.num_res_blocks + 1):
                blocks = [ResBlock(ch + skips.pop(), ch0 * mult, emb_dim, cfg.dropout, cfg.conv)]
                ch = ch0 * mult
                if level in cfg.attention_levels:
                    blocks.append(SpatialAttention(ch, cfg.head_dim))
                if level > 0 and i == cfg.num_res_blocks:
                    blocks.append(nn.Upsample(scale_factor=(1, 2, 2), mode="nearest"))
                    blocks.append(Conv3dAs2d(ch, ch, (1, 3, 3), padding=(0, 1, 1)))
                self.up.append(nn.ModuleList(blocks))
        # the output convolution is factorised too under conv 2+1d (24 -> 3 channels: 5x cheaper, measured);
        # the input one is not (12 -> 24: no faster factorised)
        self.out = nn.Sequential(_norm(ch), nn.SiLU(), _conv(ch, cfg.channels, cfg.conv))
        _zero_output(self.out[-1])

    def set_guide_basis(self, task: int, mean, components, scale: float) -> None:
        """See :meth:`ise.models.guide.StateGuide.set_basis`."""
        if self.guide is None:
            raise ValueError("this network was built without a guide video (cfg.guide is false)")
        self.guide.set_basis(task, mean, components, scale)

    def _run(self, blocks: nn.ModuleList, h: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
        for blk in blocks:
            h = blk(h, emb) if isinstance(blk, ResBlock) else blk(h)
        return h

    def forward(self, x_t: torch.Tensor, first: torch.Tensor, t: torch.Tensor, task: torch.Tensor,
                state: torch.Tensor | None = None, state_mask: torch.Tensor | None = None,
                mode: torch.Tensor | None = None) -> torch.Tensor:
        """Args: x_t (b, T, c, h, w) noisy future frames; first (b, c, h, w); t (b,) int timesteps;
        task (b,) int; state (b, state_dim) or None (→ null token); state_mask (b,) bool, False →
        null token; mode (b,) int in {0 identify, 1 plan, 2 null} (None → null). Returns v (b, T, c, h, w).
        """
        b, n, c, h, w = x_t.shape
        mode = check_network_inputs(self.cfg.frames, self.cfg.channels, len(self.cfg.channel_mult), x_t, first, mode)
        emb = self.time_mlp(timestep_embedding(t, self.cfg.base_channels))
        emb = emb + self.cond_proj(self.cond(task, state, state_mask, mode))
        if self.state_skip is not None and state is not None:
            skip = self.state_skip(state)
            emb = emb + (skip if state_mask is None else skip * state_mask[:, None].to(skip.dtype))
        x = torch.cat([x_t, first[:, None].expand(b, n, c, h, w)], dim=2)
        if self.guide is not None:
            g = self.guide(task, state, state_mask, (h, w)).to(x.dtype)
            x = torch.cat([x, g[:, 1:], g[:, :1].expand(b, n, c, h, w)], dim=2)
        hs = [self.inp(rearrange(x, "b t c h w -> b c t h w"))]
        h_ = hs[-1]
        for blocks in self.down:
            h_ = self._run(blocks, h_, emb)
            hs.append(h_)
        h_ = self._run(self.mid, h_, emb)
        for blocks in self.up:
            h_ = self._run(blocks, torch.cat([h_, hs.pop()], dim=1), emb)
        return rearrange(self.out(h_), "b c t h w -> b t c h w")
