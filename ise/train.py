"""The `train` stage's work: fit the video model (resumable, MLflow-logged), the upsampler, then metrics.

Orchestration only: the models (``ise.models``) know nothing of MLflow, checkpoints on disk or resume
rules; this module wires them to the data (``ise.data.datamodule``), Lightning's Trainer and the MLflow
run (``ise.tracking``). Every step keeps the order of the original single function, so the global RNG
draws (module initialisation, upsampler initialisation) and hence the trained weights are unchanged.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from pathlib import Path

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.loggers import MLFlowLogger
from lightning.pytorch.utilities.rank_zero import rank_zero_only
from mlflow.exceptions import MlflowException

from ise.constants import TASKS, task_index
from ise.data.datamodule import ClipSet, Source, load_source_clips, make_datamodule, resize_video, to_model
from ise.data.embeddings import load_embeddings, pca_basis
from ise.models.checkpoint import CKPT_FILE, load_module, read_checkpoint
from ise.models.module import UpsamplerModule, VideoDiffusionModule
from ise.models.precision import resolve_precision
from ise.models.quality import plan_quality, write_sample_gif
from ise.params import TrainParams
from ise.tracking import artifact_location, end_killed, ensure_experiment, tracking_uri

log = logging.getLogger(__name__)

# params that may change between an interrupted run and its resumption (schedule, hardware, logging);
# any other change makes the old checkpoint a different model
RESUMABLE = {"max_steps", "val_every_n_steps", "sample_every_n_steps", "checkpoint_every_n_steps", "sr_steps",
             "sr_batch_size", "sr_base_channels", "num_workers", "accelerator", "devices", "strategy",
             "num_nodes", "precision", "mlflow_experiment", "sampling_solver", "sampling_spacing"}

ADDED_LATER = {"state_skip": False, "state_lr_mult": 1.0, "success_share": None, "p_plan": 0.5, "network": "unet3d",
               "time_shift": "default", "p_cross": 0.0, "guide": False, "snr_floor": 0.0,
               "cross_nearest": 0, "p_loo": 0.0, "conv": "3d", "task_shares": None}
"""Model params added after models were written: the value a saved ``params.json`` without them
was trained with (so a model trained before they existed is kept when they are left at that value)."""


class SampleGifs(L.Callback):
    """Every N steps, plans for fixed val first frames, with the object's canonical embedding and with the
    null embedding, written as a GIF (ground truth | conditioned | null) and logged to the MLflow run."""

    def __init__(self, clips: ClipSet, every: int, out_dir: Path, n: int = 4, sampler: dict | None = None):
        idx = [i for i in range(len(clips)) if clips.success[i] and clips.state_idx[i] >= 0][:n]
        self.batch = [clips[i] for i in idx]
        self.every, self.out_dir, self.sampler = every, Path(out_dir), sampler or {}

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx):
        step = trainer.global_step
        if self.batch and step % self.every == 0 and step > 0 and trainer.is_global_zero:
            path = write_sample_gif(module, self.batch, self.out_dir / f"samples_step{step:06d}.gif", **self.sampler)
            exp = getattr(trainer.logger, "experiment", None)
            if exp is not None and hasattr(trainer.logger, "run_id"):
                exp.log_artifact(trainer.logger.run_id, str(path), "samples")


def _devices(devices: int | str):
    """``train.devices`` as Lightning takes it: "auto", a count, or a list of indices from "0,1"."""
    if isinstance(devices, int) or devices == "auto":
        return devices
    return [int(x) for x in devices.split(",")] if "," in devices else int(devices)


def data_fingerprint(raw: Path, emb_dir: Path, tasks: list[str], extra: tuple[Source, ...] = ()) -> dict[str, str]:
    """md5 of what a model is trained on: the episode index and each task's embeddings file (and each
    ``extra`` source's, under ``<its raw folder>/``)."""
    files = {"index": Path(raw) / "index.parquet", **{f"embeddings/{t}": Path(emb_dir) / f"{t}.npz" for t in tasks}}
    for src in extra:
        files[f"{src.raw}/index"] = Path(src.raw) / "index.parquet"
        files.update({f"{src.raw}/embeddings/{t}": Path(src.emb_dir) / f"{t}.npz" for t in src.tasks})
    out = {}
    for name, f in files.items():
        h = hashlib.md5()
        with open(f, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 22), b""):
                h.update(block)
        out[name] = h.hexdigest()
    return out


def _set_aside_if_incompatible(p: TrainParams, video_dir: Path, data: dict[str, str]) -> None:
    """Keep `video_dir` for resuming only if its model params match ``p`` and it was trained on the same
    ``data`` (:func:`data_fingerprint`); else move it aside (not delete) and train afresh."""
    saved, saved_data = video_dir / "params.json", video_dir / "data.json"
    now = {k: v for k, v in json.loads(json.dumps(p.model_dump())).items() if k not in RESUMABLE}
    if video_dir.exists() and (video_dir / CKPT_FILE).exists():
        old = json.loads(saved.read_text()) if saved.exists() else None
        old = ({**ADDED_LATER, **{k: v for k, v in old.items() if k not in RESUMABLE}} if old is not None
               else None)
        old_data = json.loads(saved_data.read_text()) if saved_data.exists() else None
        changed = sorted(k for k in now if old is None or old.get(k) != now[k])
        if old_data != data:  # a model written before data.json existed cannot show its data: set aside too
            changed.append("training data (data/raw index or embeddings)")
        if changed:
            n = 1
            while video_dir.with_name(f"{video_dir.name}.prev-{n}").exists():
                n += 1
            dest = video_dir.with_name(f"{video_dir.name}.prev-{n}")
            log.warning("%s changed since %s was written: moved it to %s and training from scratch in a new "
                        "MLflow run", ", ".join(changed), video_dir / CKPT_FILE, dest)
            video_dir.rename(dest)
    video_dir.mkdir(parents=True, exist_ok=True)
    saved.write_text(json.dumps(p.model_dump(), indent=1, sort_keys=True) + "\n")
    saved_data.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


def n_task_tokens(tasks: list[str]) -> int:
    """Task embeddings the model holds: the suite's five (any subset of them: the default model's
    shape), or up to the highest :func:`ise.constants.task_index` of an extra task trained beside them."""
    return max(len(TASKS), 1 + max(task_index(t) for t in tasks))


def video_module(p: TrainParams, state_dim: int, emb_dir: Path,
                 extra: tuple[Source, ...] = ()) -> VideoDiffusionModule:
    """The video diffusion module of the train params, its arguments by name (and the guide's PCA bases,
    each task's from its source: ``emb_dir``, or the ``extra`` source that holds it)."""
    if p.guide and (p.encoder != "pixels" or p.state != "pca"):
        raise ValueError(f"train.guide decodes the state through the pixels encoder's PCA basis: it needs "
                         f"train.encoder: pixels and train.state: pca (got {p.encoder!r}, {p.state!r})")
    unet = {"base_channels": p.base_channels, "channel_mult": tuple(p.channel_mult), "num_res_blocks": p.num_res_blocks,
            "attention_levels": tuple(p.attention_levels), "state_dim": state_dim, "n_tasks": n_task_tokens(p.tasks),
            "state_skip": p.state_skip, "network": p.network, "time_shift": p.time_shift, "guide": p.guide,
            "conv": p.conv}
    # the planner reads these back from the checkpoint to build its state vectors the same way
    data_info = {"state": p.state, "encoder": p.encoder, "resolution": p.resolution, "tasks": list(p.tasks)}
    module = VideoDiffusionModule(
        unet=unet, lr=p.lr, ema_decay=p.ema_decay, p_drop_state=p.p_drop_state, p_drop_mode=p.p_drop_mode,
        num_timesteps=p.num_timesteps, sampling_steps=p.sampling_steps, min_snr_gamma=p.min_snr_gamma,
        guidance_scale=p.guidance_scale, data=data_info, p_plan=p.p_plan, state_lr_mult=p.state_lr_mult,
        snr_floor=p.snr_floor)
    if p.guide:
        where = {t: Path(src.emb_dir) for src in extra for t in src.tasks}
        for task in p.tasks:
            basis = pca_basis(load_embeddings(where.get(task, Path(emb_dir)) / f"{task}.npz"))
            for net in (module.net, module.ema):
                net.set_guide_basis(task_index(task), *basis)
    return module


def run_name(p: TrainParams) -> str:
    """The train run's MLflow name: what was trained, e.g. `train default: unet3d 2+1d base 24, batch 8, 1600 steps`."""
    return (f"train {p.preset}: {p.network} {p.conv} base {p.base_channels}, batch {p.batch_size}, "
            f"{p.max_steps} steps")


def mlflow_logger(p: TrainParams, run_file: Path, n_params: int, precision: str) -> MLFlowLogger:
    """The Lightning MLflow logger of the run in ``run_file`` (a new run when there is none), params logged."""
    uri = tracking_uri()
    ensure_experiment(p.mlflow_experiment, uri)  # created with the pipeline's experiment tags; the logger finds it
    run_id = run_file.read_text().strip() if run_file.exists() else None
    logger = MLFlowLogger(experiment_name=p.mlflow_experiment, tracking_uri=uri, run_id=run_id, run_name=run_name(p),
                          artifact_location=artifact_location(p.mlflow_experiment, uri), log_model=False)
    if rank_zero_only.rank != 0:  # a DDP worker process: rank 0 owns the run (its id is in run_file)
        return logger
    run_file.parent.mkdir(parents=True, exist_ok=True)
    run_file.write_text(logger.run_id + "\n")
    try:
        logger.log_hyperparams({"train": p.model_dump(), "n_params": n_params, "precision_resolved": precision})
    except MlflowException as err:  # MLflow params are immutable: a resumed run whose (resumable) params changed
        if "Changing param values is not allowed" not in str(err):
            raise
        log.warning("resuming MLflow run %s with changed params (%s); the run keeps its original params",
                    logger.run_id, str(err).split(" for run ID")[0])
        logger.experiment.set_tag(logger.run_id, "resumed_with_changed_params", "true")
    return logger


def fit_video(p: TrainParams, module: VideoDiffusionModule, dm, logger: MLFlowLogger, video_dir: Path,
              precision: str) -> dict:
    """Fit (or resume from ``video_dir/last.ckpt``) and validate; the fit's figures survive a finished rerun."""
    ckpt = ModelCheckpoint(dirpath=video_dir, filename="step{step:06d}", auto_insert_metric_name=False,
                           every_n_train_steps=p.checkpoint_every_n_steps, save_last=True, save_top_k=1, monitor=None,
                           enable_version_counter=False)  # a moved directory still overwrites its own last.ckpt
    gifs = SampleGifs(dm.val_set, p.sample_every_n_steps, video_dir / "samples", sampler=p.sampler())
    trainer = L.Trainer(max_steps=p.max_steps, accelerator=p.accelerator, devices=_devices(p.devices),
                        strategy=p.strategy, num_nodes=p.num_nodes, precision=precision, logger=logger,
                        callbacks=[ckpt, gifs], val_check_interval=p.val_every_n_steps, check_val_every_n_epoch=None,
                        gradient_clip_val=1.0, log_every_n_steps=10, enable_model_summary=False,
                        num_sanity_val_steps=0)
    last = video_dir / CKPT_FILE
    resume = last if last.exists() else None
    if resume:
        log.info("resuming from %s (MLflow run %s)", resume, logger.run_id)
    t0 = time.perf_counter()
    start_step = read_checkpoint(resume)["global_step"] if resume else 0  # a corrupt one: named, with its fix
    trainer.fit(module, datamodule=dm, ckpt_path=resume)
    fit_seconds = time.perf_counter() - t0
    steps_done = trainer.global_step - start_step
    samples_per_s = steps_done * p.batch_size / fit_seconds if steps_done > 0 else None
    val = trainer.validate(module, datamodule=dm, verbose=False)[0]
    train_loss = float(np.mean(module.recent_losses)) if module.recent_losses else None  # last 50 steps
    fit_file = video_dir / "fit_stats.json"
    if steps_done > 0 and trainer.is_global_zero:
        fit_file.write_text(json.dumps({"train/loss": train_loss, "samples_per_s": samples_per_s,
                                        "fit_seconds": round(fit_seconds, 1), "steps": trainer.global_step}) + "\n")
    elif fit_file.exists():
        prev = json.loads(fit_file.read_text())
        if prev.get("steps") == trainer.global_step:
            train_loss, samples_per_s, fit_seconds = prev["train/loss"], prev["samples_per_s"], prev["fit_seconds"]
            log.info("training had already finished at step %d: train/loss and samples/s are the fit's (%s)",
                     trainer.global_step, fit_file)
    return {"val": val, "steps": trainer.global_step, "train/loss": train_loss, "samples_per_s": samples_per_s,
            "fit_seconds": fit_seconds, "rank": trainer.global_rank}


def upsampler_precision(precision: str, accelerator: str) -> str:
    """fp32 where the video model's bf16 would run on CPU: torch 2.13's CPU bf16 Conv3d backward at the
    upsampler's shape aborts ("double free or corruption"), reproducible in isolation; the upsampler is
    small, so fp32 costs little."""
    if precision == "bf16-mixed" and accelerator in ("auto", "cpu") and not torch.cuda.is_available():
        return "32-true"
    return precision


def fit_upsampler(p: TrainParams, sources: list[Source], sr_dir: Path, precision: str,
                  data: dict[str, str] | None = None) -> tuple[UpsamplerModule, float | None]:
    """The 32² → 128² upsampler on training clips (of every source), or the one in ``sr_dir`` if trained
    with these params on the same ``data`` (:func:`data_fingerprint`)."""
    sr = UpsamplerModule(p.sr_base_channels)
    setting = {k: getattr(p, k) for k in ("sr_steps", "sr_batch_size", "sr_base_channels", "seed", "resolution",
                                          "tasks", "encoder")}
    setting["data"] = data
    sr_file = sr_dir / "params.json"
    if p.sr_steps > 0 and (sr_dir / CKPT_FILE).exists() and sr_file.exists() \
            and json.loads(sr_file.read_text()).get("setting") == json.loads(json.dumps(setting)):
        # already trained with these params: keep its weights (the evaluation may have used them)
        log.info("upsampler already trained with these params: reusing %s", sr_dir / CKPT_FILE)
        return (load_module(UpsamplerModule, sr_dir / CKPT_FILE),
                json.loads(sr_file.read_text())["sr_loss"])
    if p.sr_steps <= 0:
        return sr, None
    train_full = load_source_clips(sources, "train", p.resolution, keep_full=True, state=p.state)[1]
    gen = torch.Generator().manual_seed(p.seed)
    pick = torch.randperm(len(train_full), generator=gen)[: max(p.sr_batch_size * 50, 64)].tolist()
    high = to_model(np.stack([resize_video(v, 4 * p.resolution) for v in train_full[pick]]))
    low = to_model(np.stack([resize_video(v, p.resolution) for v in train_full[pick]]))
    data = torch.utils.data.TensorDataset(low, high)
    # no logger: its hparams (lr) would clash with the video model's in the same MLflow run
    trainer = L.Trainer(max_steps=p.sr_steps, accelerator=p.accelerator, devices=1,
                        precision=upsampler_precision(precision, p.accelerator), logger=False,
                        enable_checkpointing=False, enable_model_summary=False)
    trainer.fit(sr, torch.utils.data.DataLoader(data, batch_size=p.sr_batch_size, shuffle=True, generator=gen))
    sr_loss = float(trainer.callback_metrics.get("sr/loss", float("nan")))
    sr_dir.mkdir(parents=True, exist_ok=True)
    trainer.save_checkpoint(sr_dir / CKPT_FILE)
    sr_file.write_text(json.dumps({"setting": setting, "sr_loss": sr_loss}, sort_keys=True) + "\n")
    return sr, sr_loss


def train_all(p: TrainParams, raw: Path, emb_dir: Path, out: Path, extra: tuple[Source, ...] = ()) -> dict:
    """Video model into ``out/video``, upsampler into ``out/upsampler``; returns the stage's metrics.

    ``p.tasks`` come from ``raw`` / ``emb_dir``, except those an ``extra`` source holds (the door's
    joint model: its videos in ``data/door/raw``)."""
    L.seed_everything(p.seed, workers=True)
    # The EMA copy of zero-initialised layers decays towards tiny values: without flushing denormals
    # to zero, the per-step EMA update ran at denormal speed and made a CPU step 3-6x slower.
    torch.set_flush_denormal(True)
    video_dir, sr_dir = out / "video", out / "upsampler"
    precision = resolve_precision(p.precision, p.accelerator)
    elsewhere = {t for src in extra for t in src.tasks}
    if not elsewhere <= set(p.tasks):
        raise ValueError(f"extra sources hold tasks {sorted(elsewhere - set(p.tasks))} that train.tasks does not list")
    own = [t for t in p.tasks if t not in elsewhere]
    sources = [Source(Path(raw), Path(emb_dir), tuple(own)), *extra]
    data = data_fingerprint(raw, emb_dir, own, extra)
    _set_aside_if_incompatible(p, video_dir, data)
    dm = make_datamodule(raw, emb_dir, own, p.resolution, p.batch_size, p.num_workers, p.seed, p.state,
                         p.balance_tasks, p.success_share, p.p_cross, p.cross_nearest, p.p_loo, extra=tuple(extra),
                         draw_shares=p.task_shares)
    dm.setup()
    module = video_module(p, dm.train_set.states.shape[1], emb_dir, tuple(extra))
    n_params = sum(x.numel() for x in module.net.parameters())
    log.info("video model: %.2fM parameters, precision %s, %d train / %d val clips", n_params / 1e6, precision,
             len(dm.train_set), len(dm.val_set))
    logger = mlflow_logger(p, video_dir / "mlflow_run_id", n_params, precision)
    try:
        return _fit_and_measure(p, sources, video_dir, sr_dir, precision, data, module, dm, logger, n_params)
    except (KeyboardInterrupt, SystemExit):  # Lightning turns an interrupt into sys.exit(1) after its cleanup
        if rank_zero_only.rank == 0 and logger.run_id is not None:
            end_killed([logger.run_id])
        raise


def _fit_and_measure(p, sources, video_dir, sr_dir, precision, data, module, dm, logger, n_params):
    fit = fit_video(p, module, dm, logger, video_dir, precision)
    if fit["rank"] != 0:  # DDP: the other processes stop after the fit; rank 0 measures and writes
        return None
    sr, sr_loss = fit_upsampler(p, sources, sr_dir, precision, data)

    # the core premise on held-out objects
    heldout, heldout_full = load_source_clips(sources, ["val", "test"], p.resolution, keep_full=True, state=p.state)
    q = plan_quality(module, sr.net.eval() if p.sr_steps > 0 else None, heldout, heldout_full, seed=p.seed,
                     **p.sampler())
    gif = write_sample_gif(module, [heldout[i] for i in range(len(heldout)) if heldout.success[i]
                                    and heldout.state_idx[i] >= 0][:6], video_dir / "samples" / "heldout_final.gif",
                           **p.sampler())
    val = fit["val"]
    metrics = {
        "train/loss": fit["train/loss"],
        "val/loss": float(val["val/loss"]),
        # the same val clips, noise and timesteps with the null embedding: > val/loss iff e is used
        "val/loss_null_state": float(val["val/loss_null_state"]),
        # the same clips with a same-θ training object's embedding from another layout (retrieval's best)
        "val/loss_cross_state": float(val["val/loss_cross_state"]),
        "val_per_task": {task: {k.split("/")[-1]: float(v) for k, v in val.items() if k.startswith(f"val_task/{task}/")}
                         for task in p.tasks if f"val_task/{task}/loss" in val},
        "samples_per_s": fit["samples_per_s"],
        "fit_seconds": round(fit["fit_seconds"], 1),
        "steps": fit["steps"],
        "n_params": n_params,
        "precision": precision,
        "sr_loss": sr_loss,
        "plan_psnr_cond": q["cond"]["mean"], "plan_psnr_cond_sem": q["cond"]["sem"],
        "plan_psnr_null": q["null"]["mean"], "plan_psnr_null_sem": q["null"]["sem"],
        "plan_ssim_cond": q["cond_ssim"]["mean"], "plan_ssim_null": q["null_ssim"]["mean"],
        "plan_psnr_cond_minus_null": q["cond_minus_null"]["mean"],
        "plan_psnr_cond_minus_null_sem": q["cond_minus_null"]["sem"],
        "plan_quality": q,
    }
    logger.log_metrics({k: v for k, v in metrics.items() if isinstance(v, (int, float)) and v is not None},
                       step=fit["steps"])
    logger.experiment.log_artifact(logger.run_id, str(gif), "samples")
    logger.experiment.log_text(logger.run_id, json.dumps(metrics, indent=1, sort_keys=True, default=str),
                               "metrics.json")
    return metrics
