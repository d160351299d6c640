"""The trained video model at inference, without Lightning: plan sampling, and loading the train stage's
checkpoints into plain torch modules.

Importing Lightning costs ~5–10 s per process on a 2-core CPU (its torchmetrics and torch._dynamo
imports), which every evaluation stage and every evaluation worker paid only to read a checkpoint.
:class:`PlanSampler` holds the sampling both classes share (the Lightning module that trains and
:class:`TrainedVideoModel` that plans), so there is one sampler; :func:`load_video_model` and
:func:`load_upsampler` read the checkpoints Lightning wrote (``state_dict``, ``hyper_parameters``)
into the same networks, with the same weights: the EMA network's for planning, the upsampler's.
"""

from __future__ import annotations

from pathlib import Path

import torch

from ise.models import MODE_PLAN
from ise.models.checkpoint import CheckpointError, fix_hint, read_checkpoint
from ise.models.diffusion import VideoDiffusion
from ise.models.unet import UNetConfig, make_network
from ise.models.upsampler import Upsampler
from ise.params import default

DIFFUSION_KEYS = ("num_timesteps", "sampling_steps", "min_snr_gamma", "snr_floor")
"""The module's hyperparameters that make its :class:`VideoDiffusion` (in this order)."""


class HParams(dict):
    """A checkpoint's hyperparameters: a dict whose keys also read as attributes, as Lightning's ``hparams``."""

    def __getattr__(self, key: str):
        try:
            return self[key]
        except KeyError:
            raise AttributeError(key) from None


def make_diffusion(hparams: dict) -> VideoDiffusion:
    """The module's schedule from its hyperparameters; a key a checkpoint predates takes the `train`
    params' default (as the module's keyword defaults are)."""
    return VideoDiffusion(*(hparams.get(k, default("train", k)) for k in DIFFUSION_KEYS))


class PlanSampler:
    """Sampling plans from a video model that has ``ema`` (and ``net``), ``diffusion`` and ``hparams``."""

    @torch.no_grad()
    def sample(self, first: torch.Tensor, task: torch.Tensor, state: torch.Tensor | None = None,
               state_mask: torch.Tensor | None = None, mode: int = MODE_PLAN,
               generator: torch.Generator | None = None, guidance_scale: float | None = None,
               use_ema: bool = True, steps: int | None = None, solver: str = default("train", "sampling_solver"),
               spacing: str = default("train", "sampling_spacing"), guidance_steps: int | None = None,
               net: torch.nn.Module | None = None, noise: torch.Tensor | None = None) -> torch.Tensor:
        """Plans: (b, 7, 3, h, w) future frames in [−1, 1] given first frames (b, 3, h, w).

        ``steps`` (None: the trained ``sampling_steps``), ``solver``, ``spacing`` and ``guidance_steps``
        choose the sampler (:meth:`VideoDiffusion.sample`). ``net``: the network to sample with instead
        of the EMA (``use_ema``) or the trained one, e.g. the planner's bf16-weight copy of the EMA.
        ``noise``: the starting noise (b, 7, 3, h, w) (None: drawn from ``generator``)."""
        net = net if net is not None else (self.ema if use_ema else self.net)
        b = first.shape[0]
        modes = torch.full((b,), mode, dtype=torch.long, device=first.device)
        scale = self.hparams.get("guidance_scale", default("train", "guidance_scale")) if guidance_scale is None \
            else guidance_scale
        if state is None:  # the null embedding: guidance would only repeat the same prediction
            scale = 0.0

        def cond(x, t):
            return net(x, first, t, task, state, state_mask, modes)

        def null(x, t):
            return net(x, first, t, task, None, None, modes)

        def pair(x, t):  # conditioned and null in one call: a masked-out state is the null embedding
            mask = torch.ones(b, dtype=torch.bool, device=first.device) if state_mask is None else state_mask
            off = torch.zeros_like(mask)
            v = net(torch.cat([x, x]), torch.cat([first, first]), torch.cat([t, t]), torch.cat([task, task]),
                    torch.cat([state, state]), torch.cat([mask, off]), torch.cat([modes, modes]))
            return v[:b], v[b:]

        shape = (b, net.cfg.frames, net.cfg.channels, *first.shape[-2:])
        return self.diffusion.sample(cond, shape, generator, first.device, null, scale, steps=steps, pair_fn=pair,
                                     solver=solver, spacing=spacing, guidance_steps=guidance_steps, noise=noise)


class TrainedVideoModel(PlanSampler):
    """A trained video model for planning: its EMA network (frozen, eval mode), schedule and
    hyperparameters (``hparams.data``: the state space and resolution it was trained on)."""

    def __init__(self, hparams: dict, ema: torch.nn.Module):
        self.hparams = HParams(hparams)
        self.ema = ema.requires_grad_(False).eval()
        self.diffusion = make_diffusion(self.hparams)

    @property
    def net(self):
        raise AttributeError("a TrainedVideoModel holds the EMA network only (the one planning uses); load the "
                             "checkpoint with ise.models.module.VideoDiffusionModule for the trained one")

    def eval(self) -> "TrainedVideoModel":
        return self


def _weights(ckpt: dict, prefix: str) -> dict:
    return {k[len(prefix):]: v for k, v in ckpt["state_dict"].items() if k.startswith(prefix)}


def _load(path: Path, missing_hint: str, what: str, build):
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint {path} is missing: {missing_hint}")
    ckpt = read_checkpoint(path)
    hparams = dict(ckpt.get("hyper_parameters") or {})
    try:
        return build(hparams, ckpt)
    except (KeyError, TypeError, RuntimeError, ValueError) as err:
        raise CheckpointError(f"checkpoint {path} does not hold {what} ({type(err).__name__}: {err}); "
                              f"{fix_hint(path)}") from err


def load_video_model(path: str | Path, missing_hint: str = "run `dvc repro train`") -> TrainedVideoModel:
    """The EMA network of a VideoDiffusionModule checkpoint as a :class:`TrainedVideoModel` (CPU);
    CheckpointError naming the file and the fix when it is missing or does not hold that module."""

    def build(hparams, ckpt):
        ema = make_network(UNetConfig(**hparams["unet"]))
        ema.load_state_dict(_weights(ckpt, "ema."))  # strict: every weight present, none left over
        return TrainedVideoModel(hparams, ema)

    return _load(Path(path), missing_hint, "a trained video model", build)


def load_upsampler(path: str | Path, missing_hint: str = "run `dvc repro train`") -> torch.nn.Module:
    """The network of an UpsamplerModule checkpoint (CPU, frozen, eval mode); CheckpointError as
    :func:`load_video_model`."""

    def build(hparams, ckpt):
        net = Upsampler(hparams.get("base_channels", default("train", "sr_base_channels")))
        net.load_state_dict(_weights(ckpt, "net."))
        return net.requires_grad_(False).eval()

    return _load(Path(path), missing_hint, "a trained upsampler", build)
