"""The Video Plan Generator at evaluation time: the trained model, its upsampler and its state space.

:func:`load_planner` reads ``data/models/video/last.ckpt`` (EMA weights) and
``data/models/upsampler/last.ckpt`` into plain torch modules (:mod:`ise.models.sampling`: no Lightning
import in evaluation). :meth:`Planner.plan` turns the real first frame and n state
vectors (or the null embedding) into n 8-frame plans: DDIM (or the sampler it is given) at the
diffusion resolution, then super-resolution to the frame size. Sampling runs under bf16 autocast on
AMX CPUs (as training did), with copies of the networks whose weights are already bf16
(:func:`ise.models.precision.bf16_weights`: the same results without a weight cast per call).
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import numpy as np
import torch

from ise.data.datamodule import resize_video, to_model, to_uint8
from ise.encoders import subsample_indices
from ise.constants import CKPT_FILE
from ise.models import MODE_PLAN
from ise.models.sampling import load_upsampler, load_video_model
from ise.models.precision import bf16_weights, native_bf16


def autocast(enabled: bool):
    return torch.autocast("cpu", dtype=torch.bfloat16) if enabled else contextlib.nullcontext()


def load_planner(models_dir: Path, upsample: bool = True, sampler: dict | None = None, cast_weights: bool = True,
                 first_noise: float = 0.0):
    """The Planner of a `train` stage output directory; clear errors when it is missing.

    ``sampler``: keywords of the module's ``sample`` (``EvaluateParams.sampler``: steps, solver,
    spacing, guidance scale and steps); None samples with the model's own DDIM settings.
    ``cast_weights``, ``first_noise``: see :class:`Planner`."""
    models_dir = Path(models_dir)
    module = load_video_model(models_dir / "video" / CKPT_FILE)
    sr = None
    if upsample:
        sr = load_upsampler(models_dir / "upsampler" / CKPT_FILE,
                            "run `dvc repro train` (train.sr_steps > 0) or set evaluate.upsample: false")
    return Planner(module, sr, bf16=native_bf16(), sampler=sampler, cast_weights=cast_weights, first_noise=first_noise)


class Planner:
    def __init__(self, module, upsampler=None, bf16: bool = False, sampler: dict | None = None,
                 cast_weights: bool = True, first_noise: float = 0.0):
        """``cast_weights``: under bf16, plan and refine with copies of the networks whose weights are
        bf16 (false: the fp32 networks, which autocast casts at every call; the same results, slower).
        ``first_noise``: σ of the Gaussian noise on the first frame each candidate is conditioned on
        (model units; ``evaluate.first_frame_noise``), 0: none."""
        self.module, self.bf16 = module, bf16
        cast = bf16 and cast_weights
        self.net = bf16_weights(module.ema) if cast else module.ema  # what planning and refinement run
        self.upsampler = bf16_weights(upsampler) if cast and upsampler is not None else upsampler
        self.sampler = dict(sampler or {})
        self.first_noise = float(first_noise)
        data = module.hparams.get("data") or {}
        self.state_kind = data.get("state", "raw")
        self.resolution = int(data.get("resolution", 32))

    def to_model_frame(self, frame: np.ndarray) -> torch.Tensor:
        """uint8 (H, W, 3) real frame → float (3, r, r) in [−1, 1] at the diffusion resolution."""
        return to_model(resize_video(frame[None], self.resolution))[0]

    def to_model_video(self, frames: np.ndarray) -> torch.Tensor:
        """uint8 (T, H, W, 3) real video → float (8, 3, r, r): 8 evenly spaced frames at the model's size."""
        return to_model(resize_video(frames[subsample_indices(len(frames), 8)], self.resolution))

    @torch.no_grad()
    def plan(self, first: np.ndarray, task: int, states: np.ndarray | None, n: int, seed: int) -> dict:
        """n plans from the real first frame (H, W, 3) uint8: :meth:`sample` then :meth:`upsample`.

        Args:
            states: (n, D) state vectors in the model's space, or None for the null embedding.
            seed: the sampler noise (the same seed gives the same plans).

        Returns:
            ``low`` float (n, 8, 3, r, r) in [−1, 1] (frame 0 = the real first frame); ``frames`` uint8
            (n, 8, H, W, 3) at the first frame's size (super-resolved, or bicubic when the planner has no
            upsampler: ``evaluate.upsample: false``; frame 0 replaced by
            the real frame); ``seconds`` {"sampler", "upsample"}.
        """
        low, seconds = self.stack(self.sample(first, task, states, n, seed))
        return self.upsample(low, first, seconds)

    @staticmethod
    def stack(made: list[tuple[torch.Tensor, float]]) -> tuple[torch.Tensor, float]:
        """:meth:`sample`'s candidates as one (n, 8, 3, r, r) tensor, and their summed sampler seconds."""
        return torch.stack([x for x, _ in made]), float(sum(sec for _, sec in made))

    def noise(self, seed: int, n: int) -> torch.Tensor:
        """The starting noise of candidates 0 … n−1 under ``seed``: (n, 7, 3, r, r) from one generator.
        Row i does not depend on n (torch draws a prefix of the same stream; tested), so candidate i
        starts from the same noise in a request for any n ≥ i + 1."""
        cfg = self.net.cfg
        return torch.randn((n, cfg.frames, cfg.channels, self.resolution, self.resolution),
                           generator=torch.Generator().manual_seed(seed))

    def conditioning_frame(self, f0: torch.Tensor, seed: int, i: int) -> torch.Tensor:
        """The first frame candidate i is conditioned on: ``f0`` itself, or with ``first_noise`` on it,
        drawn from (seed, i) alone (the same for candidate i whatever n)."""
        if not self.first_noise:
            return f0
        g = torch.Generator().manual_seed(int(np.random.SeedSequence([seed, i, 0xF17]).generate_state(1)[0]))
        return f0 + self.first_noise * torch.randn(f0.shape, generator=g)

    @torch.no_grad()
    def sample(self, first: np.ndarray, task: int, states: np.ndarray | None, n: int, seed: int,
               which: list[int] | None = None) -> list[tuple[torch.Tensor, float]]:
        """The plans at the diffusion resolution, each with its sampler seconds: (8, 3, r, r) in [−1, 1]
        (frame 0 = the real first frame) for each candidate in ``which`` (None: 0 … n−1).

        Candidate i starts from row i of :meth:`noise` and is denoised alone (a batch of one, its
        classifier-free pair beside it), so it is a function of the frame, the task, ``states[i]``, the
        seed and i only: the same plan whatever n it was asked with (with ``first_noise``, candidate i's
        noisy first frame is drawn from (seed, i) too; its frame 0 is the real frame). (A batched call would make it depend
        on the batch: oneDNN picks other kernels for batch 1 than for larger batches, which changes the
        last bits, under bf16 visibly.) That is what lets runs that ask for different n share candidates
        (:mod:`ise.planning.memo`); it costs ~5 % over one batched call on a 2-core CPU."""
        f0 = self.to_model_frame(first)[None]
        task_t = torch.full((1,), task, dtype=torch.long)
        st = None if states is None else torch.as_tensor(np.asarray(states), dtype=torch.float32)
        mask = None if states is None else torch.ones(1, dtype=torch.bool)
        which = list(range(n)) if which is None else list(which)
        noise = self.noise(seed, max(which) + 1) if which else None
        out = []
        for i in which:
            t0 = time.perf_counter()
            with autocast(self.bf16):
                fut = self.module.sample(self.conditioning_frame(f0, seed, i), task_t,
                                         None if st is None else st[i:i + 1], mask, MODE_PLAN,
                                         net=self.net, noise=noise[i:i + 1], **self.sampler)
            out.append((torch.cat([f0, fut[0].float().clamp(-1, 1)], dim=0), time.perf_counter() - t0))
        return out

    @torch.no_grad()
    def upsample(self, low: torch.Tensor, first: np.ndarray, sampler_seconds: float) -> dict:
        """:meth:`plan`'s output from its ``low`` plans (the sampler's seconds passed through)."""
        import cv2

        t1 = time.perf_counter()
        size = first.shape[0]
        if self.upsampler is not None:
            if size != 4 * self.resolution:
                raise ValueError(f"the upsampler makes {4 * self.resolution}² plans from {self.resolution}² ones, but the "
                                 f"scene's frames are {size}²: render the envs at {4 * self.resolution}² or set "
                                 "evaluate.upsample: false (bicubic upsampling)")
            with autocast(self.bf16):  # (inference only: the bf16 Conv3d *backward* is what aborts)
                frames = to_uint8(self.upsampler(low).float())
        else:
            frames = np.stack([[cv2.resize(f, (size, size), interpolation=cv2.INTER_CUBIC) for f in v]
                               for v in to_uint8(low)])
        frames[:, 0] = first
        return {"low": low, "frames": frames, "seconds": {"sampler": sampler_seconds,
                                                          "upsample": time.perf_counter() - t1}}
