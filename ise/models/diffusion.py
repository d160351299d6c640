"""The diffusion process: cosine schedule, v-parameterisation, min-SNR weighting, DDIM sampling.

Symbols (Ho et al. 2020; Salimans & Ho 2022, "Progressive distillation", §4; Hang et al. 2023,
"Efficient diffusion training via min-SNR weighting"):

- ᾱ_t (``alphas_cumprod``) from the cosine schedule of Nichol & Dhariwal 2021 (diffusers'
  ``squaredcos_cap_v2``), T = 100 training steps (design §4);
- forward process  x_t = √ᾱ_t · x_0 + √(1 − ᾱ_t) · ε;
- v-target         v   = √ᾱ_t · ε − √(1 − ᾱ_t) · x_0            (Salimans & Ho, eq. 9 in their notation);
- SNR(t) = ᾱ_t / (1 − ᾱ_t); the min-SNR-γ weight of the v-loss is min(SNR, γ) / (SNR + 1), γ = 5
  (Hang et al.: the x_0-space weight min(SNR, γ) divided by SNR + 1); with a floor φ > 0 the x_0-space
  weight is max(min(SNR, γ), φ), which lifts the high-noise steps (SNR < φ) that min-SNR all but
  ignores (weight ≈ SNR: 0.006 at t = 95) — the steps where a plan's coarse layout is decided;
- DDIM (Song et al. 2021, η = 0), 25 steps: diffusers' ``DDIMScheduler`` supplies the timesteps and the
  update (or ``DPMSolverMultistepScheduler``, DPM-Solver++ 2M, for fewer steps); the loop (with optional classifier-free guidance over the state embedding,
  v = v_null + (1 + s) · (v_cond − v_null), s = 0 is off) is written out in :meth:`VideoDiffusion.sample`.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

from ise.params import sampler_problem

ModelFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (x_t, t) -> v


def make_scheduler(num_timesteps: int = 100, solver: str = "ddim", spacing: str = "leading"):
    common = dict(num_train_timesteps=num_timesteps, beta_schedule="squaredcos_cap_v2",
                  prediction_type="v_prediction", timestep_spacing=spacing)
    if solver == "ddim":
        from diffusers import DDIMScheduler

        return DDIMScheduler(**common, clip_sample=False, set_alpha_to_one=True)
    if solver == "dpmpp":
        from diffusers import DPMSolverMultistepScheduler

        return DPMSolverMultistepScheduler(**common, algorithm_type="dpmsolver++", solver_order=2,
                                           lower_order_final=True, final_sigmas_type="zero")
    raise ValueError(sampler_problem(solver, spacing))


class VideoDiffusion(nn.Module):
    """Holds ᾱ_t and implements q-sampling, the v-target, the weighted loss and DDIM sampling."""

    def __init__(self, num_timesteps: int = 100, sampling_steps: int = 25, min_snr_gamma: float = 5.0,
                 snr_floor: float = 0.0):
        super().__init__()
        self.num_timesteps, self.sampling_steps, self.gamma = num_timesteps, sampling_steps, min_snr_gamma
        self.floor = snr_floor
        sched = make_scheduler(num_timesteps)
        self.register_buffer("alphas_cumprod", sched.alphas_cumprod.clone().float(), persistent=False)

    def _abar(self, t: torch.Tensor, ndim: int) -> torch.Tensor:
        return self.alphas_cumprod.to(t.device)[t].reshape(-1, *([1] * (ndim - 1)))

    def q_sample(self, x0: torch.Tensor, t: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """x_t = √ᾱ_t x_0 + √(1−ᾱ_t) ε."""
        a = self._abar(t, x0.ndim)
        return a.sqrt() * x0 + (1 - a).sqrt() * noise

    def v_target(self, x0: torch.Tensor, t: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """v = √ᾱ_t ε − √(1−ᾱ_t) x_0."""
        a = self._abar(t, x0.ndim)
        return a.sqrt() * noise - (1 - a).sqrt() * x0

    def snr_weight(self, t: torch.Tensor) -> torch.Tensor:
        """max(min(SNR_t, γ), φ) / (SNR_t + 1): the min-SNR-γ weight for a v-prediction loss (φ = 0: plain)."""
        a = self.alphas_cumprod.to(t.device)[t]
        snr = a / (1 - a)
        return torch.clamp(torch.clamp(snr, max=self.gamma), min=self.floor) / (snr + 1)

    def loss(self, model_fn: ModelFn, x0: torch.Tensor, t: torch.Tensor | None = None,
             noise: torch.Tensor | None = None, generator: torch.Generator | None = None) -> torch.Tensor:
        """Per-sample min-SNR-weighted MSE between predicted and true v, shape (b,)."""
        b = x0.shape[0]
        if t is None:
            t = torch.randint(0, self.num_timesteps, (b,), device=x0.device, generator=generator)
        if noise is None:
            noise = torch.randn(x0.shape, device=x0.device, dtype=x0.dtype, generator=generator)
        v = model_fn(self.q_sample(x0, t, noise), t).float()
        mse = ((v - self.v_target(x0, t, noise).float()) ** 2).flatten(1).mean(1)
        return self.snr_weight(t) * mse

    @torch.no_grad()
    def sample(self, model_fn: ModelFn, shape: tuple[int, ...], generator: torch.Generator | None = None,
               device: str | torch.device = "cpu", null_fn: ModelFn | None = None,
               guidance_scale: float = 0.0, steps: int | None = None,
               pair_fn: Callable[[torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]] | None = None,
               solver: str = "ddim", spacing: str = "leading", guidance_steps: int | None = None,
               noise: torch.Tensor | None = None) -> torch.Tensor:
        """DDIM (η = 0) or DPM-Solver++ from pure noise in ``steps`` steps (None: ``sampling_steps``);
        returns x_0 of ``shape`` (not clamped, as the reference). ``noise``: the starting x_T of ``shape``
        (None: drawn from ``generator``).

        Guidance needs v_null: from ``pair_fn(x, t) → (v_cond, v_null)`` (one network call on a doubled
        batch, cheaper on a CPU) when given, else from ``null_fn``. ``guidance_steps`` = k guides only
        the first (noisiest) k steps, where a plan's coarse layout is decided (None: every step).
        """
        steps = steps or self.sampling_steps
        problem = sampler_problem(solver, spacing, steps, self.num_timesteps)
        if problem:
            raise ValueError(problem)
        sched = make_scheduler(self.num_timesteps, solver, spacing)
        sched.set_timesteps(steps)
        step_kw = {"eta": 0.0} if solver == "ddim" else {}
        x = torch.randn(shape, generator=generator, device=device) if noise is None else noise.to(device)
        guided = bool(guidance_scale) and (pair_fn is not None or null_fn is not None)
        for i, t in enumerate(sched.timesteps):
            tt = torch.full((shape[0],), int(t), device=device, dtype=torch.long)
            guide = guided and (guidance_steps is None or i < guidance_steps)
            if guide and pair_fn is not None:
                v, v_null = (y.float() for y in pair_fn(x, tt))
            else:
                v = model_fn(x, tt).float()
                v_null = null_fn(x, tt).float() if guide else None
            if guide:
                v = v_null + (1.0 + guidance_scale) * (v - v_null)
            x = sched.step(v, t, x, **step_kw).prev_sample
        return x
