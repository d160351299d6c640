"""The shared planner / identification video diffusion model (design §2, §4).

Three objects (design §S rule 5): ``unet.VideoUNet`` (the network, tensors in and out),
``diffusion.VideoDiffusion`` (cosine schedule, v-target, min-SNR loss, DDIM sampling written out) and
``module.VideoDiffusionModule`` (Lightning: optimiser, EMA, logging). ``upsampler`` is the separate
32² → 128² super-resolution model; ``quality`` measures held-out plans (PSNR / SSIM, sample GIFs),
``precision`` picks bf16 or fp32, ``presets`` resolves ``train.preset``. None of them knows about DVC or
MLflow: ``ise.train`` runs the `train` stage (Trainer, MLflow run, resume rules) on top of them.
"""

MODE_IDENTIFY, MODE_PLAN, MODE_NULL = 0, 1, 2
"""Mode token values (reference: 1 = success/planning, 0 = failure/identification, 2 = null)."""


def check_network_inputs(frames: int, channels: int, levels: int, x_t, first, mode):
    """The input contract both networks share: x_t (b, frames, channels, h, w), first (b, channels, h, w),
    h and w divisible by 2^(levels − 1). Returns ``mode``, or the null mode for every sample if None."""
    import torch  # torch stays out of `import ise.models`

    b, n, c, h, w = x_t.shape
    if first.shape != (b, c, h, w):
        raise ValueError(f"first frame must be (b, c, h, w) = {(b, c, h, w)}, got {tuple(first.shape)}")
    if n != frames or c != channels:
        raise ValueError(f"x_t must have {frames} frames of {channels} channels, got {tuple(x_t.shape)}")
    div = 2 ** (levels - 1)
    if h % div or w % div:
        raise ValueError(f"frame size {h}x{w} must be divisible by {div}")
    return torch.full((b,), MODE_NULL, dtype=torch.long, device=x_t.device) if mode is None else mode
