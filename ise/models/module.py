"""Lightning modules: the video diffusion model (optimiser, EMA, mode/embedding dropout) and the upsampler.

Training targets (design §2): *planning* (mode = plan) learns from successful videos, *identification*
(mode = identify) from all videos of an object, failures included; both conditioned on the object's
canonical embedding. A success video is drawn as a planning sample or an identification sample with
probability ½ each; failures are identification samples. Then, independently, the embedding is
replaced by the learned null token with probability ``p_drop_state`` and the mode by the null mode with
``p_drop_mode`` (½ each in the reference), which is what classifier-free guidance needs.
"""

from __future__ import annotations

import copy

import lightning as L
import torch
import torch.nn.functional as F

from ise.constants import ALL_TASKS
from ise.models import MODE_IDENTIFY, MODE_NULL, MODE_PLAN
from ise.models.diffusion import VideoDiffusion
from ise.models.presets import PRESETS
from ise.models.sampling import PlanSampler
from ise.params import default
from ise.models.unet import UNetConfig, make_network
from ise.models.upsampler import Upsampler


def _train(key: str):
    return default("train", key)


class VideoDiffusionModule(PlanSampler, L.LightningModule):
    """Trains the planner / identification model; plans with :meth:`PlanSampler.sample` (shared with
    :class:`ise.models.sampling.TrainedVideoModel`, what evaluation loads without Lightning)."""

    def __init__(self, unet: dict, lr: float = PRESETS["default"]["lr"], ema_decay: float = _train("ema_decay"),
                 p_drop_state: float = _train("p_drop_state"), p_drop_mode: float = _train("p_drop_mode"),
                 num_timesteps: int = _train("num_timesteps"), sampling_steps: int = _train("sampling_steps"),
                 min_snr_gamma: float = _train("min_snr_gamma"), guidance_scale: float = _train("guidance_scale"),
                 data: dict | None = None, p_plan: float = _train("p_plan"),
                 state_lr_mult: float = _train("state_lr_mult"), snr_floor: float = _train("snr_floor")):
        """Keyword defaults are the `train` params' (``ise.params.default``; ``lr``: the default preset's)."""
        super().__init__()
        self.save_hyperparameters()
        self.net = make_network(UNetConfig(**unet))
        self.ema = copy.deepcopy(self.net).requires_grad_(False)
        self.diffusion = VideoDiffusion(num_timesteps, sampling_steps, min_snr_gamma, snr_floor)
        self.recent_losses: list[float] = []  # the last 50 training losses, for the final train/loss

    # ------------------------------------------------------------------ training
    def _modes(self, success: torch.Tensor) -> torch.Tensor:
        plan = success & (torch.rand(success.shape, device=success.device) < self.hparams.p_plan)
        mode = torch.where(plan, MODE_PLAN, MODE_IDENTIFY)
        drop = torch.rand(success.shape, device=success.device) < self.hparams.p_drop_mode
        return torch.where(drop, MODE_NULL, mode).long()

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        video = batch["video"]
        first, x0 = video[:, 0], video[:, 1:]
        mode = self._modes(batch["success"])
        keep = batch["has_state"] & (torch.rand(video.shape[0], device=video.device) >= self.hparams.p_drop_state)

        def model_fn(x, t):
            return self.net(x, first, t, batch["task"], batch["state"], keep, mode)

        loss = self.diffusion.loss(model_fn, x0).mean()
        self.log("train/loss", loss, prog_bar=True, on_step=True, on_epoch=False)
        self.recent_losses = (self.recent_losses + [float(loss.detach())])[-50:]
        return loss

    @torch.no_grad()
    def on_train_batch_end(self, outputs, batch, batch_idx) -> None:
        step = self.global_step
        decay = min(self.hparams.ema_decay, (1 + step) / (10 + step))
        # (callers on CPU should torch.set_flush_denormal(True): see ise.train)
        torch._foreach_lerp_(list(self.ema.parameters()), [p.detach() for p in self.net.parameters()], 1 - decay)

    def on_validation_epoch_start(self) -> None:
        self._val_sums: dict[tuple[int, str], list[float]] = {}

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        """val/loss with the EMA net, fixed noise and timesteps per batch (comparable across runs).

        The same clips, noise and timesteps also with the null embedding (``val/loss_null_state``: above
        val/loss iff the embedding is used) and with a same-θ training object's embedding from another
        layout (``val/loss_cross``: what retrieval can at best return for an unseen scene); per task too.
        """
        video = batch["video"]
        first, x0 = video[:, 0], video[:, 1:]
        g = torch.Generator(device="cpu").manual_seed(10_000 + batch_idx)
        t = torch.randint(0, self.diffusion.num_timesteps, (video.shape[0],), generator=g).to(video.device)
        noise = torch.randn(x0.shape, generator=g).to(video.device)
        mode = torch.where(batch["success"], MODE_PLAN, MODE_IDENTIFY).long()
        cross = batch["has_cross"] & batch["has_state"]
        cross_state = torch.where(cross[:, None], batch["cross_state"], batch["state"])

        def fn(state, mask):
            return lambda x, tt: self.ema(x, first, tt, batch["task"], state, mask, mode)

        losses = {"own": self.diffusion.loss(fn(batch["state"], batch["has_state"]), x0, t, noise),
                  "null": self.diffusion.loss(fn(None, None), x0, t, noise),
                  "cross": self.diffusion.loss(fn(cross_state, batch["has_state"]), x0, t, noise)}
        b = video.shape[0]
        self.log("val/loss", losses["own"].mean(), prog_bar=True, batch_size=b)
        self.log("val/loss_null_state", losses["null"].mean(), batch_size=b)
        self.log("val/loss_cross_state", losses["cross"].mean(), batch_size=b)
        for k in batch["task"].unique().tolist():
            sel = (batch["task"] == k) & batch["has_state"]
            for name, v in losses.items():
                acc = self._val_sums.setdefault((k, name), [0.0, 0])
                acc[0] += float(v[sel].sum())
                acc[1] += int(sel.sum())

    def on_validation_epoch_end(self) -> None:
        for k in sorted({k for k, _ in self._val_sums}):
            m = {name: s / n for (kk, name), (s, n) in self._val_sums.items() if kk == k and n > 0}
            if len(m) < 3:
                continue
            task = ALL_TASKS[k]
            self.log(f"val_task/{task}/loss", m["own"])
            self.log(f"val_task/{task}/loss_null_state", m["null"])
            self.log(f"val_task/{task}/loss_cross_state", m["cross"])
            # relative gaps: > 0 iff the own / same-θ embedding predicts the clip better than null
            self.log(f"val_task/{task}/gap_own", (m["null"] - m["own"]) / m["null"])
            self.log(f"val_task/{task}/gap_cross", (m["null"] - m["cross"]) / m["null"])

    def configure_optimizers(self):
        mult = self.hparams.state_lr_mult
        if mult == 1.0:  # one group, as checkpoints written before the multiplier existed
            return torch.optim.Adam(self.net.parameters(), lr=self.hparams.lr, betas=(0.9, 0.99))
        state = [p for n, p in self.net.named_parameters() if n.startswith(("state_skip.", "cond.state.", "state."))]
        ids = {id(p) for p in state}
        rest = [p for p in self.net.parameters() if id(p) not in ids]
        groups = [{"params": rest}] + ([{"params": state, "lr": self.hparams.lr * mult}] if state else [])
        return torch.optim.Adam(groups, lr=self.hparams.lr, betas=(0.9, 0.99))


class UpsamplerModule(L.LightningModule):
    """Trains the 32² → 128² upsampler on (area-downsampled, ground-truth) frame pairs, L1 loss."""

    def __init__(self, base_channels: int = _train("sr_base_channels"), lr: float = 2e-4):
        super().__init__()
        self.save_hyperparameters()
        self.net = Upsampler(base_channels)

    def training_step(self, batch, batch_idx):
        low, high = batch
        loss = F.l1_loss(self.net(low), high)
        self.log("sr/loss", loss, prog_bar=True)
        return loss

    def configure_optimizers(self):
        return torch.optim.Adam(self.net.parameters(), lr=self.hparams.lr)
