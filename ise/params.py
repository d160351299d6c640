"""Typed, validated access to `params.yaml`: one frozen pydantic model per section.

The field docstrings below are the documentation of `params.yaml` (pydantic keeps each as the field's
`description`, `use_attribute_docstrings`). Stages load their section with
`load_section(path, "calibrate")`; the library below them receives the model and never reads YAML
(design §S rule 3). `dvc exp run -S calibrate.n_seeds=80` edits `params.yaml` itself, so overrides go
through the same validation.

Validation happens at load time and reports every problem of a section at once, each naming the dotted
key, the offending value and what is allowed:

    calibrate.n_seedz: unknown key (value 3); did you mean 'n_seeds'? Allowed keys: n_seeds, ...

Pydantic does the checking in strict mode (an int field takes no `true`, `2.5` or `"3"`; a bool field
no `1`), with two allowances for YAML: a float field takes an int, or a numeric string such as `1e-4`
(which YAML 1.1 reads as a string), and a tuple field takes a list. `_explain` rewrites pydantic's
errors into the messages above.

Adding a field: one declaration with its constraints, `n_seeds: int = Field(100, ge=1)`, then its
docstring on the next line. Ranges are `ge`/`le` (inclusive), option sets `Literal[...]` (`Task` for the suite's tasks), container
lengths `min_length`, constraints on every element `list[Annotated[float, Field(ge=0)]]`, mutable
defaults `Field(default_factory=...)`. Adding a section: subclass `SectionModel`, decorate with
`@section("name")`.
"""

from __future__ import annotations

import difflib
import types
import typing
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from pydantic.fields import FieldInfo

from ise.constants import ISE_LATENTS, TASKS, AnyTask, Appearance, Background, Task

__all__ = [
    "SECTIONS",
    "ActionBenchParams",
    "ActionParams",
    "CalibrateParams",
    "BaselinesParams",
    "CollectParams",
    "DataScaleParams",
    "ConditioningParams",
    "EncodeParams",
    "EvaluateParams",
    "REJECT_KERNELS",
    "ReportParams",
    "SweepAxis",
    "SweepsParams",
    "TrainParams",
    "EnvsParams",
    "ParamsError",
    "default",
    "field_docs",
    "load_params",
    "load_section",
    "parse_section",
    "read_yaml",
    "section",
    "SectionModel",
]

T = TypeVar("T", bound=BaseModel)


class ParamsError(ValueError):
    """A params file or section is malformed: unknown section or key, wrong type, value out of range."""


SECTIONS: dict[str, type[BaseModel]] = {}
"""Registry: params.yaml section name → its model. Filled by `@section`."""


def section(name: str) -> Callable[[type[T]], type[T]]:
    """Class decorator registering a model as the schema of params.yaml section `name`."""

    def register(cls: type[T]) -> type[T]:
        if not (isinstance(cls, type) and issubclass(cls, BaseModel)):
            raise TypeError(f"@section({name!r}) needs a pydantic model, got {cls!r}")
        if name in SECTIONS and SECTIONS[name] is not cls:
            raise ValueError(f"params section {name!r} is already registered to {SECTIONS[name].__name__}")
        SECTIONS[name] = cls
        return cls

    return register


class SectionModel(BaseModel):
    """Base of every section: unknown keys rejected, immutable, strict types, docstrings kept as docs."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, use_attribute_docstrings=True,
                              validate_default=True)


# --- sections --------------------------------------------------------------------------------------


@section("envs")
class EnvsParams(SectionModel):
    """How the collect stage renders the experience data. Read by `collect` only: every other stage
    builds its envs at 128², the size the upsampler turns the 32² plans into (docs/design.md §3), and the
    horizon is the suite's 500 steps (`ise.envs.make_env`)."""

    image_size: int = Field(128, ge=32, le=512)
    """Side of the square frames the collected videos are rendered at, in pixels."""


@section("calibrate")
class CalibrateParams(SectionModel):
    """Calibration sweep of the scripted policies: success with the correct guess, with random guesses,
    and the band of guess errors that still succeeds (`reports/calibration/summary.json`)."""

    n_seeds: int = Field(100, ge=1)
    """Number of evaluation seeds (episodes) per task and swept setting."""
    seed_start: int = Field(100_000, ge=0)
    """First evaluation seed; seeds are `seed_start … seed_start + n_seeds − 1`, disjoint from the
    seeds used for data collection."""
    tasks: list[AnyTask] = Field(default_factory=lambda: list(TASKS), min_length=1)
    """Tasks to calibrate: the five suite tasks by default; also an extra task (`turn_faucets`)."""
    n_offsets: int = Field(11, ge=3)
    """Number of guess errors swept per continuous task, symmetric around 0 (0 is always added)."""
    max_error: dict[str, Annotated[float, Field(ge=0.0)]] = Field(
        default_factory=lambda: {"push_bar": 0.05, "pick_bar": 0.125, "slide_brick": 0.025})
    """Half-width of the guess-error sweep per continuous task, in the guess's unit (m)."""
    workers: int = Field(2, ge=1)
    """Worker processes running episodes in parallel."""
    brick_heights: int = Field(25, ge=2)
    """Slide brick: push heights in the coarse friction × height grid that re-checks the push-height
    table (`ise/envs/brick_heights.json`)."""
    brick_frictions: int = Field(9, ge=1)
    """Slide brick: ramp frictions, spread over U(0.24, 0.40), in that coarse grid."""
    mlflow_experiment: str = Field("calibrate", min_length=1)
    """MLflow experiment the calibration runs are logged to."""


Preset = Literal["default", "paper", "paper28"]  # the collect presets (ise/data/collect.py PRESETS)


@section("collect")
class CollectParams(SectionModel):
    """Scripted data collection into `data/raw/<task>/*.tar` and `data/raw/index.parquet` (design §3)."""

    preset: Preset = "default"
    """Layouts × θ values × failures per task (`ise/data/collect.py` PRESETS): `paper` is the paper's
    design (10 layouts × the whole θ grid, each object failing with every other value: 6000/250,
    6000/250, 1560/130, 20/20, 20/20 failed/successful), `paper28` its 28 % variant, `default` sized
    to collect all five tasks in ≤ 10 minutes on 2 cores."""
    design: Literal["crossed", "per_object"] = "crossed"
    """`crossed`: every layout (scene seed) with every planned θ, as the paper; `per_object`: the same
    number of objects, each on a layout of its own (the first frame then identifies the object)."""
    tasks: list[Task] = Field(default_factory=lambda: list(TASKS), min_length=1)
    """Tasks to collect."""
    layouts: dict[str, Annotated[int, Field(ge=1)]] = Field(default_factory=dict)
    """Per-task override of the preset's number of layouts (empty: the preset's)."""
    thetas: dict[str, Annotated[int, Field(ge=1)]] = Field(default_factory=dict)
    """Per-task override of the θ values per layout, spread evenly over the training grid (empty: the
    preset's; more than the grid has means the whole grid)."""
    failures: dict[str, Annotated[int, Field(ge=0)]] = Field(default_factory=dict)
    """Per-task override of the preset's wrong-guess attempts per object (at most θ values − 1)."""
    n_frames: int = Field(16, ge=2, le=500)
    """Frames stored per episode, evenly spaced over it, first and last included."""
    objects_per_shard: int = Field(10, ge=1)
    """Objects per WebDataset shard (a shard is also the unit of parallel work)."""
    val_fraction: float = Field(0.1, ge=0.0, le=0.5)
    """Share of layouts in the validation split (all objects of a layout share its split)."""
    test_fraction: float = Field(0.1, ge=0.0, le=0.5)
    """Share of layouts in the test split."""
    split_seed: int = Field(0, ge=0)
    """Seed of the layout permutation that assigns splits."""
    workers: int = Field(2, ge=1)
    """Worker processes rendering shards in parallel."""


@section("encode")
class EncodeParams(SectionModel):
    """Video features, per-task PCA and canonical embeddings (`data/embeddings/<encoder>/<task>.npz`),
    and the retrieval-quality report (`reports/encode/retrieval.json`)."""

    encoder: Literal["pixels", "dinov2", "clip", "r3m"] = "pixels"
    """Context encoder E: `pixels` (offline default, downsampled frames, no weights), `dinov2`, `clip`
    or `r3m` (need weights, see `weights`)."""
    weights: str | None = None
    """Local weights: a `save_pretrained` directory or HF hub id (dinov2, clip; cached copies are used
    offline), or the R3M `model.pt` path. None: the encoder's default hub id (dinov2, clip)."""
    allow_download: bool = False
    """Let transformers download missing weights (needs internet); off: only local files are used."""
    n_frames: int = Field(8, ge=2)
    """F: frames uniformly subsampled from each video, first and last included (design §2: 8)."""
    pca_dim: int = Field(32, ge=1)
    """PCA dimension per task (the paper: 32), fitted on the training videos."""
    batch_size: int = Field(64, ge=1)
    """Frames per encoder forward pass."""
    device: str = "cpu"
    """Torch device for the neural encoders."""
    tau: float = Field(0.1, ge=1e-6)
    """Retrieval temperature τ in p_i ∝ exp(−d_i/τ) (the headline retrieval figure)."""
    tau_sweep: list[Annotated[float, Field(ge=1e-6)]] = Field(default_factory=lambda: [0.01, 0.03, 0.1, 0.3, 1.0])
    """Further τ values reported, to show what τ does (small: nearest entry; large: uniform)."""
    tasks: list[Task] = Field(default_factory=lambda: list(TASKS), min_length=1)
    """Tasks to encode."""
    mlflow_experiment: str = Field("encode", min_length=1)
    """MLflow experiment of the retrieval-quality run."""


@section("train")
class TrainParams(SectionModel):
    """The shared planner / identification video diffusion model and its upsampler (design §4), trained
    with Lightning into `data/models/`. Size fields left `null` take the preset's value."""

    preset: Literal["default", "paper"] = "default"
    """`default`: a 1.7M-parameter 3-level U-Net with factorised (2+1)-D convolutions, base 24, batch 8,
    1600 steps (the train stage ≈ 25 min, fp32, on a 2-core AVX2 CPU); `paper`: 3×3×3 convolutions, base 128, mult (1, 2, 3, 4),
    2 res blocks, attention at ×2/×4/×8, batch 128, 12k steps."""
    encoder: str = "pixels"
    """Whose canonical embeddings condition the model (`data/embeddings/<encoder>/`)."""
    resolution: int = Field(32, ge=8)
    """Diffusion resolution (design §4: 32²; the upsampler brings plans to 128²)."""
    base_channels: int | None = Field(None, ge=4)
    """U-Net base channels (preset: 24 / 128)."""
    conv: Literal["3d", "2+1d"] | None = None
    """How the U-Net's residual blocks convolve: `3d` (3×3×3, the paper's) or `2+1d` (a 3×3 convolution
    per frame, then a 3-tap one over time: 12 of the 27 taps, `ise.models.unet.SpaceTimeConv`).
    null: the preset's (2+1d / 3d)."""
    channel_mult: list[Annotated[int, Field(ge=1)]] | None = None
    """Channel multiplier per level (preset: [1, 2, 2] / [1, 2, 3, 4])."""
    num_res_blocks: int | None = Field(None, ge=1)
    """Residual blocks per level (preset: 1 / 2)."""
    attention_levels: list[Annotated[int, Field(ge=0)]] | None = None
    """Levels (0 = full resolution) with spatial attention (preset: [2] / [1, 2, 3])."""
    state_skip: bool = False
    """Add a zero-initialised linear projection of the state embedding straight to the timestep
    embedding, beside the pooled task/state/mode tokens of design §4 (false: the pooled path only, as
    the default model was trained). Fine-tuned for 300 steps onto the default model it did not make
    plans depend on the embedding (the old `benchmarks/conditioning.py`); kept for larger budgets."""
    state_lr_mult: float = Field(1.0, ge=0.0)
    """Learning-rate multiplier of the state embedding's projections (the skip and the state token)."""
    network: Literal["unet3d", "frames2d"] | None = "unet3d"
    """`unet3d`: the 3D U-Net of design §4 (3×3×3 convolutions, pooled task/state/mode tokens);
    `frames2d`: a 2D U-Net over the 8 frames stacked on channels with the embedding added straight to
    the timestep embedding (`ise/models/frames2d.py`). null: the preset's."""
    time_shift: Literal["default", "scale_shift"] = "default"
    """frames2d: how each residual block applies the timestep + conditioning embedding (diffusers'
    `resnet_time_scale_shift`: `default` adds a shift, `scale_shift` a scale and a shift)."""
    guide: bool = True
    """With the `pixels` encoder and the `pca` state: also give the network the video the state
    embedding encodes, decoded through the task's PCA basis, as input channels (`ise/models/guide.py`)."""
    p_cross: float = Field(0.5, ge=0.0, le=1.0)
    """Probability that a training clip is conditioned on the canonical embedding of a training object
    with the same θ on another layout instead of its own object's (what retrieval returns for an
    unseen scene at test time)."""
    cross_nearest: int = Field(2, ge=0)
    """With `p_cross`: draw the same-θ object from the k training layouts whose first frame is nearest
    to the clip's (0: from any other layout); the val clips' same-θ embedding is then the nearest's."""
    p_loo: float = Field(0.0, ge=0.0, le=1.0)
    """Probability that a training clip conditioned on its own object's embedding gets that embedding
    as an unseen layout's would be: its canonical video reconstructed by a PCA fitted without the
    clip's layout, then projected as usual (what the own embedding of a held-out scene looks like:
    part of it lies outside the training layouts' span). 0: off."""
    batch_size: int | None = Field(None, ge=1)
    """Clips per step (preset: 8 / 128)."""
    max_steps: int | None = Field(None, ge=1)
    """Optimiser steps (preset: 1600 / 12000)."""
    lr: float | None = Field(None, ge=0.0)
    """Adam learning rate (preset: 2e-4 / 1e-4, the paper's)."""
    state: Literal["pca", "raw"] = "pca"
    """State embedding fed to the model: `pca` (the task's PCA projection of the canonical video,
    scaled to unit RMS per component) or `raw` (the encoder feature itself, as the reference)."""
    balance_tasks: bool = True
    """Draw training clips with equal probability per task (the default data has 14x more push-bar
    than open-box clips); false: uniform over clips."""
    task_shares: dict[AnyTask, Annotated[float, Field(gt=0.0, le=1.0)]] | None = None
    """With `balance_tasks`: share of the training draws of the tasks named (task → share), the other
    tasks splitting the rest equally; null: every task equally likely. The door's joint model
    (`door.task_share`) sets `{open_door: 0.4}`: the paper's 40 % door, 60 % suite."""
    success_share: float | None = Field(0.5, ge=0.0, le=1.0)
    """Share of each task's training draws that are successful videos (the planning targets); null:
    their natural share (push bar: 13 %, box and faucet: 50 %). With `balance_tasks` false it applies
    over all clips."""
    p_plan: float = Field(1.0, ge=0.0, le=1.0)
    """Probability that a successful clip trains the planning mode (else identification; failures
    always train identification) before `p_drop_mode` applies."""
    ema_decay: float = Field(0.995, ge=0.0, le=1.0)
    """EMA decay per step; EMA weights are used for sampling and val/loss."""
    p_drop_state: float = Field(0.2, ge=0.0, le=1.0)
    """Probability of replacing the state embedding by the null token in training."""
    p_drop_mode: float = Field(0.2, ge=0.0, le=1.0)
    """Probability of replacing the mode token by the null mode in training."""
    num_timesteps: int = Field(100, ge=2)
    """Diffusion training timesteps (paper: 100)."""
    sampling_steps: int = Field(4, ge=1)
    """Sampler steps of the plans the train stage samples itself (plan quality, GIFs) and the model's
    default for `evaluate.sampling_steps: null` (paper: 25 DDIM steps)."""
    sampling_solver: Literal["ddim", "dpmpp"] = "dpmpp"
    """Sampler of the train stage's own plans (plan quality, GIFs): `dpmpp` (DPM-Solver++ 2M, the
    evaluation's) or `ddim` (the paper's)."""
    sampling_spacing: Literal["leading", "trailing"] = "trailing"
    """Timestep spacing of that sampler (`dpmpp` needs `trailing`)."""
    min_snr_gamma: float = Field(5.0, ge=0.01)
    """γ of the min-SNR loss weight (paper: 5)."""
    snr_floor: float = Field(1.0, ge=0.0)
    """Floor φ of the x0-space loss weight, max(min(SNR, γ), φ): φ = 1 gives the high-noise steps, where
    a plan's coarse layout is decided, the weight 1/(SNR + 1) instead of min-SNR's ≈ SNR (0 = off)."""
    guidance_scale: float = Field(2.0, ge=0.0)
    """Classifier-free guidance over the state embedding, w in v_null + (1 + w)(v_cond − v_null); 0 = off
    (the paper's default). 2: chosen from w ∈ {1, 2, 3} by the conditioning measurement on its own scene
    seeds (disjoint from Table 1's), docs/results.md."""
    precision: Literal["auto", "bf16-mixed", "32-true", "16-mixed"] = "auto"
    """`auto`: bf16 autocast on GPUs and on CPUs with native bf16 (AMX-BF16, AVX512-BF16), fp32 elsewhere."""
    accelerator: str = "auto"
    """Lightning accelerator (`auto`, `cpu`, `gpu`)."""
    devices: int | str = "auto"
    """Lightning devices: `auto`, a count (`2`, `8`; `-S train.devices=8` works) or a list of device
    indices as a string (`"0,1"`)."""
    strategy: str = "auto"
    """Lightning strategy (`auto`, `ddp`, ...)."""
    num_nodes: int = Field(1, ge=1)
    """Lightning nodes for multi-node DDP."""
    val_every_n_steps: int = Field(500, ge=1)
    """Compute val/loss every N steps."""
    sample_every_n_steps: int = Field(600, ge=1)
    """Log sample GIFs (conditioned and null embedding) every N steps."""
    checkpoint_every_n_steps: int = Field(100, ge=1)
    """Write `last.ckpt` every N steps (an interrupted run resumes from it)."""
    sr_steps: int = Field(200, ge=0)
    """Training steps of the 32² → 128² upsampler (0: skip)."""
    sr_batch_size: int = Field(2, ge=1)
    """Clips per upsampler step."""
    sr_base_channels: int = Field(16, ge=4)
    """Upsampler width."""
    num_workers: int = Field(0, ge=0)
    """DataLoader workers (the clips are in memory: 0 is fastest on 2 cores)."""
    seed: int = Field(0, ge=0)
    """Seed of initialisation, data order, dropout and the metric samples."""
    tasks: list[AnyTask] = Field(default_factory=lambda: list(TASKS), min_length=1)
    """Tasks the shared model is trained on (the suite's; the door's joint model adds `open_door`, whose
    videos the door pipeline collects apart)."""
    mlflow_experiment: str = Field("train", min_length=1)
    """MLflow experiment of the training run."""

    @model_validator(mode="after")
    def _devices_ok(self):
        d = self.devices
        ok = (d >= 1 or d == -1) if isinstance(d, int) else (
            d == "auto" or all(x.strip().isdigit() for x in d.split(",")))
        if not ok:
            raise ValueError(f"train.devices: {d!r} is not `auto`, a count >= 1 (or -1: all) or a list such as "
                             "\"0,1\"")
        return self

    @model_validator(mode="after")
    def _sampler_ok(self):
        problem = sampler_problem(self.sampling_solver, self.sampling_spacing, self.sampling_steps,
                                  self.num_timesteps)
        if problem:
            raise ValueError(f"train.sampling_solver / sampling_spacing: {problem}")
        return self

    def sampler(self) -> dict:
        """The sampler keywords of the module's ``sample`` for the train stage's own plans."""
        return {"steps": self.sampling_steps, "solver": self.sampling_solver, "spacing": self.sampling_spacing}


@section("action")
class ActionParams(SectionModel):
    """Action Module (design §2 step 3): plan video → tracked body → 3D subgoals → the task's policy
    parameter (`ise/action/`), and its measurement on ground-truth videos (`reports/action/decoding.json`)."""

    flow: Literal["dis", "farneback"] = "dis"
    """Dense optical flow that refines each tracked body's motion between consecutive plan frames:
    OpenCV DIS or Farneback (training-free)."""
    dis_preset: Literal["ultrafast", "fast", "medium"] = "medium"
    """DIS preset (ignored by Farneback)."""
    upsample: int = Field(2, ge=1, le=4)
    """Integer factor the grayscale frames are enlarged by before the flow."""
    search_radius: int = Field(128, ge=0)
    """Pixels (at the plan's resolution) a body's masked template is searched within in the next frame
    before the flow refines it; 0 = plain flow (loses bodies that move further than their size)."""
    motion_cost: float = Field(0.3, ge=0.0)
    """κ of the template search: added cost κ·(displacement / image side)², a weak preference for the
    smaller of two similar matches."""
    match_blur: float = Field(1.0, ge=0.0)
    """σ (px) of the Gaussian blur applied to both frames before the template search (0 = none)."""
    crop_margin: int = Field(6, ge=1)
    """Pixels around a tracked body that the refining flow sees."""
    n_points: int = Field(300, ge=8)
    """Points sampled in a body's first-frame mask and tracked (AVDC: 500 at 480×640)."""
    erode: int = Field(1, ge=0, le=5)
    """Pixels the mask is eroded by before sampling (boundary pixels mix depths)."""
    ransac_threshold: float = Field(1.0, ge=0.05)
    """RANSAC inlier threshold of the 2D similarity, in pixels at the plan's resolution."""
    ransac_iters: int = Field(100, ge=1)
    """RANSAC minimal samples tried per frame pair (AVDC: 100)."""
    translation_prior: float = Field(20.0, ge=0.0)
    """λ of the rigid fit's translation prior λ²‖t‖² (px² per m²): resolves the depth ambiguity of
    small bodies towards the least motion."""
    seed: int = Field(0, ge=0)
    """Seed of the point sampling and RANSAC (decoding is deterministic given it)."""


@section("action_bench")
class ActionBenchParams(SectionModel):
    """The Action Module's measurement on ground-truth videos (`benchmarks/action.py`, which also refits
    `ise/action/calibration.json` with `--fit`). No stage loads this section, so editing it reruns nothing."""

    tasks: list[Task] = Field(default_factory=lambda: list(TASKS), min_length=1)
    """Tasks measured."""
    max_per_task: int = Field(240, ge=1)
    """At most this many dataset videos per task and split group (fit: train; report: val + test), drawn
    at random; tasks with fewer use all."""
    degrade_size: int = Field(32, ge=8)
    """Side the ground-truth frames are downsampled to (area) and upsampled back from (bicubic), to
    mimic the video generator's resolution."""


@section("conditioning")
class ConditioningParams(SectionModel):
    """The conditioning measurement (`ise/eval/conditioning.py`): plans on unseen layouts with the null,
    the object's own and a same-θ training object's embedding, decoded and executed
    (`reports/conditioning/summary.json`)."""

    n_objects: int = Field(40, ge=2)
    """Objects probed per task, each on a fresh layout (scene seed) with a θ of the training objects."""
    seed_start: int = Field(300_000, ge=0)
    """First scene seed (task i uses seed_start + 10 000 i + …; disjoint from collection, calibration
    and evaluation seeds)."""
    upsample: bool = True
    """Super-resolve plans to 128² before decoding, as `evaluate` does (false: bicubic)."""
    guidance_scale: float | None = Field(None, ge=0.0)
    """Classifier-free guidance scale for the conditioned plans; null: `evaluate.guidance_scale`
    (whose null is the model's `train.guidance_scale`), as `evaluate` samples."""
    cross: Literal["nearest", "any"] = "nearest"
    """The same-θ training object of the `cross` condition: on the training layout whose first frame
    is nearest to the probed scene's (as retrieval with `evaluate.match_layout` returns it), or any."""
    workers: int = Field(2, ge=1)
    """Worker processes (one torch thread each)."""
    tasks: list[Task] = Field(default_factory=lambda: list(TASKS), min_length=1)
    """Tasks to measure."""
    mlflow_experiment: str = Field("conditioning", min_length=1)
    """MLflow experiment of the measurement's run."""


BASELINE_ALGOS = ("bc", "cql", "pearl_ac", "hipmdp_ac")
"""Policy-learning baselines (ise/baselines): Table 1's bc / cql and the latent-context actor-critics of
issue 25 (ise/baselines/latent.py); each is also an evaluate / report variant."""
BaselineAlgo = Literal[BASELINE_ALGOS]


@section("baselines")
class BaselinesParams(SectionModel):
    """BC and CQL from d3rlpy on single-step attempts (paper §5.3; `ise/baselines/`): one policy per algorithm
    and task under `data/baselines/<algo>/<task>/`, held-out checks in `reports/baselines/metrics.json`,
    an MLflow run per (algorithm, task). The observation is the first frame's feature, the latest failed
    interaction's PCA feature (zeros at the first attempt) and a has-failed flag; the action is the guess;
    the reward is the attempt's success."""

    algos: list[BaselineAlgo] = Field(default_factory=lambda: ["bc", "cql"], min_length=1)
    """Algorithms to train: bc (d3rlpy BC / DiscreteBC), cql (CQL / DiscreteCQL), pearl_ac (PEARL's
    context encoder with a one-step actor-critic), hipmdp_ac (HiP-MDP's outcome model and inferred latent,
    d3rlpy TD3+BC / DiscreteSAC on it): `ise/baselines/latent.py`. The default trains Table 1's two; the
    latent-context pipeline (`make latent`, section `latent`) trains pearl_ac / hipmdp_ac with this
    section's other settings."""
    tasks: list[Task] = Field(default_factory=lambda: list(TASKS), min_length=1)
    """Tasks to train a policy for (the evaluate variants bc / cql need one for every evaluate task)."""
    encoder: Literal["pixels", "dinov2", "clip", "r3m"] = "pixels"
    """Whose features the observation holds: `data/embeddings/<encoder>/` (made by the encode stage with
    encode.encoder set to it)."""
    frame_dim: int = Field(32, ge=0)
    """Principal components of the first frame's feature in the observation (PCA fitted on the training
    layouts' first frames, at most one fewer than the layouts; 0 = leave the first frame out)."""
    bc_data: Literal["success", "all"] = "success"
    """What BC imitates: the successful attempts (the demonstrations; default) or every attempt (the
    collection's wrong guesses are drawn at random, so imitating them learns their average). CQL always
    learns from every attempt with its reward."""
    workers: int = Field(2, ge=1)
    """Processes training (algorithm, task) pairs side by side, one torch thread each: two such pairs train
    1.2-1.5x faster than one after another on two threads (`benchmarks/baselines.py`); 1 trains them in this
    process."""
    n_steps: int = Field(1000, ge=1)
    """Gradient steps per (algorithm, task) (continuous CQL costs ~15x a BC step: it dominates the stage)."""
    n_steps_per_epoch: int = Field(250, ge=1)
    """Steps between logged (MLflow) training metrics."""
    batch_size: int = Field(128, ge=1)
    """Mini-batch size (single-step transitions; d3rlpy's defaults: BC 100, CQL 256, DiscreteCQL 32)."""
    hidden_units: list[Annotated[int, Field(ge=1)]] = Field(default_factory=lambda: [256, 256], min_length=1)
    """Hidden layers of every network's MLP encoder (d3rlpy VectorEncoderFactory; its default)."""
    latent_dim: int = Field(8, ge=1)
    """pearl_ac / hipmdp_ac: dimension of the latent context z (PEARL) or w (HiP-MDP)."""
    kl_weight: float = Field(0.1, ge=0)
    """pearl_ac: β of the KL(q(z | C) ‖ N(0, I)) term of the context encoder's loss (PEARL's default 0.1)."""
    n_contexts: int = Field(4, ge=1)
    """pearl_ac / hipmdp_ac: random contexts (subsets of the object's other failures) per training attempt."""
    infer_steps: int = Field(50, ge=1)
    """hipmdp_ac: Adam steps of the test-time MAP inference of w from the attempts so far."""
    device: str = Field("cpu", min_length=1)
    """Torch device for training and inference, e.g. `cpu` or `cuda:0`."""
    seed: int = Field(0, ge=0)
    """Seed of d3rlpy's initialisation and mini-batch sampling (d3rlpy.seed), and of the latent baselines'."""
    mlflow_experiment: str = Field("baselines", min_length=1)
    """MLflow experiment of the training runs."""


SOLVERS = ("ddim", "dpmpp")
"""Plan samplers (`ise.models.diffusion`): DDIM (η = 0, the paper's) or DPM-Solver++ 2M (Lu et al. 2022),
whose second-order multistep update stays close to many-step DDIM at a fraction of the steps."""
SPACINGS = ("leading", "trailing")
"""Timestep spacing (diffusers): `leading` (the paper's: 25 of 100 → 96, 92, …, 0) or `trailing`
(starts at T − 1 whatever the count)."""


def sampler_problem(solver: str, spacing: str, steps: int | None = None,
                    num_timesteps: int | None = None) -> str | None:
    """Why diffusers would sample wrongly with this sampler (None: it is fine). The checks that need
    ``steps`` or ``num_timesteps`` are skipped without them (params do not know the model's)."""
    if solver not in SOLVERS:
        return f"unknown solver {solver!r}: one of {SOLVERS}"
    if spacing not in SPACINGS:
        return f"unknown timestep spacing {spacing!r}: one of {SPACINGS}"
    if solver == "dpmpp" and spacing != "trailing":  # its `leading` grid skips the noisiest quarter (75, 72, …)
        return "solver dpmpp needs timestep_spacing: trailing (diffusers' leading spacing skips the noisiest steps)"
    if steps is None or num_timesteps is None:
        return None
    if solver == "dpmpp" and steps >= num_timesteps:  # its multistep update indexes past the end
        return f"solver dpmpp needs fewer steps than the {num_timesteps} training timesteps, got {steps}"
    if solver == "ddim" and spacing == "trailing" and num_timesteps % steps:
        # diffusers' DDIM steps to t − T // steps: off the trailing grid unless steps divides T
        return (f"solver ddim with trailing spacing needs a step count that divides the {num_timesteps} "
                f"training timesteps, got {steps}")
    return None


REJECT_KERNELS = ("l2", "features", "masked_l2", "masked_features", "dinov2")
"""Rejection distances (`evaluate.reject_kernel`), built by :func:`ise.planning.rejection.make_kernel`."""

VARIANTS = ("avdc", "ours", "ours_refine", "ours_no_retrieval", "ours_no_rejection", "attract", "ours_posterior",
            *BASELINE_ALGOS,
            "pearl_ise", "hipmdp_ise")
Variant = Literal[VARIANTS]  # the method variants of design §2 (Literal of a tuple = Literal of its items)


@section("evaluate")
class EvaluateParams(SectionModel):
    """Closed-loop replanning (design §2) per method variant and task: `reports/eval/<variant>/<task>.json`,
    an MLflow parent run per (variant, task) with a child run per trial."""

    variants: list[Variant] = Field(
        default_factory=lambda: ["avdc", "ours", "ours_refine", "ours_no_retrieval", "ours_no_rejection",
                                 "ours_posterior", "bc", "cql"],
        min_length=1)
    """Method variants (design §2 table): avdc, ours, ours_refine, ours_no_retrieval, ours_no_rejection, attract,
    ours_posterior (an extension: retrieval from every failure of the trial, `retrieval.posterior_probs`);
    the baselines bc, cql, pearl_ac, hipmdp_ac (their policy picks each guess, from the policies under the
    stage's `--baselines`: the baselines stage's bc / cql, or pearl_ac / hipmdp_ac where baselines.algos has
    them); and pearl_ise, hipmdp_ise: ours with that policy's latent, mapped into the state-embedding space, in
    place of retrieval (`ise.baselines.latent.LatentEmbedding`; they need the pearl_ac / hipmdp_ac policy).
    The default is Table 1's rows, the two ablation rows and ours_posterior; the latent-context four run in their own
    pipeline (`make latent`, section `latent`, whose `latent_baselines` stage trains the -AC policies)."""
    tasks: list[AnyTask] = Field(default_factory=lambda: list(TASKS), min_length=1)
    """Tasks evaluated (the suite's; the door pipeline's `door_eval` evaluates `open_door` on its joint model)."""
    n_trials: int = Field(8, ge=1)
    """T: trials per (variant, task) unless `n_trials_by_variant` says otherwise; trial i uses seed
    `seed_start + i` and θ drawn from the evaluation range with that seed, the same for every variant
    (paired comparisons over the trials two variants have in common)."""
    n_trials_by_variant: dict[Variant, Annotated[int, Field(ge=1)]] = Field(
        default_factory=lambda: {"avdc": 30, "ours": 30, "ours_posterior": 30, "bc": 30, "cql": 30})
    """Per-variant T overriding `n_trials` (keys: variant names; variants not evaluated are ignored):
    more trials where the paired difference avdc − ours is read, fewer for the ablations."""
    max_attempts: int = Field(14, ge=1)
    """M: attempts per trial; an unsolved trial counts as M − 1 replans (and as unsolved)."""
    seed_start: int = Field(200_000, ge=0)
    """First trial seed (collection uses object seeds < 100000, calibration 100000+)."""
    n_candidates: int = Field(2, ge=1)
    """n: candidate plans per replan for the variants that reject or attract (avdc and ours_no_rejection use 1)."""
    tau: float = Field(0.1, ge=1e-6)
    """Retrieval temperature τ: p_i ∝ exp(−d_i / τ) over the training videos' features."""
    retrieval_query: Literal["latest", "all"] = "latest"
    """Which failed interactions form the query: the latest (paper) or all of B_I (distances averaged).
    The variant `ours_posterior` reads every failure whatever this says (a product over θ)."""
    match_layout: bool = True
    """Retrieval on crossed data: replace each retrieved object by the training object with its θ on
    the training layout whose first frame is nearest to the current scene (`Retriever.nearest_layout`)."""
    layout_distance: Literal["frame", "object"] = "object"
    """How `match_layout` (and the `conditioning` stage's cross embedding) measures "nearest": the
    whole first frame by the encoder's distance (`frame`, where the arm's start pose dominates), or
    the task object's first-frame mask (`object`: blurred-mask L2, masks rendered from each training
    scene)."""
    refine_steps: int = Field(20, ge=0)
    """Adam steps on the embedding per replan (`ours_refine`; the reference used 40-100; on 2 CPU cores
    40 steps × 4 draws cost ~25 s per replan, so the default is 20 × 1)."""
    refine_lr: float = Field(1e-3, ge=0.0)
    """Adam learning rate of refinement (paper: 1e-3)."""
    refine_batch: int = Field(1, ge=1)
    """Noise / timestep draws per refinement step (the loss averages over them)."""
    refine_shared: bool = True
    """`ours_refine`: refine one embedding per replan (drawn from N(μ, Σ)) and condition all n
    candidates on it, so that they differ by their sampler noise, as the reference's
    `refine_from_scratch` does; false: refine one draw per candidate (n times the refinement cost)."""
    reject_kernel: Literal[REJECT_KERNELS] = "l2"
    """K of the rejection (and attraction) module over the candidate plans and the failed ones (design §2):
    `l2` on raw pixels (the paper's); `features`: the encode stage's features (its encoder and PCA, the
    space retrieval compares videos in; offline with `encode.encoder: pixels`); `masked_l2`: L2 on the
    pixels of the task object's region only (its first-frame mask from the renderer, dilated by
    `mask_dilate` px at the plan resolution; the paper's "Seg + L2"); `masked_features`: the `features`
    distance with every pixel outside that region set to grey (the paper's "Seg + DINO", offline);
    `dinov2`: DINOv2 cosine (needs DINOv2 weights: `reject_weights`)."""
    reject_weights: str | None = None
    """`reject_kernel: dinov2`: its DINOv2 weights, a `save_pretrained` folder or an HF hub id looked up
    in the local Hugging Face cache (null: the encoder's default hub id). Apart from `encode.weights`,
    which are the retrieval encoder's (`encode.encoder`; none for the offline `pixels`)."""
    mask_dilate: int = Field(2, ge=0)
    """`reject_kernel: masked_l2` / `masked_features`: pixels the object's first-frame mask is dilated by at the plan resolution
    (32²: 2 px ≈ 1.5 cm on the table), so that the object's region covers where it starts to move."""
    upsample: bool = True
    """Bring plans to 128² with the trained super-resolution model before decoding (false: bicubic)."""
    first_frame_noise: float = Field(0.0, ge=0.0)
    """σ of Gaussian noise added to the first frame the planner conditions on (model units, frames in
    [−1, 1]), drawn per candidate, so n candidates differ by more than their sampler noise (the
    paper's real-robot door, §5.6); the plan's frame 0 stays the real frame. 0: off."""
    background: Background = "plain"
    """The evaluation scenes' table and floor (`ise.constants.BACKGROUNDS`): `plain` (metaworld's wood, what
    the data is collected on), `pixel_noise` (every texel random, per scene) or `uniform_noise` (one random
    colour per texture, per scene). Visual only: layout, θ and dynamics are the plain scene's; the
    planner, retrieval and rejection see the noise (issue 24's noisy backgrounds: sweep this key)."""
    appearance: Appearance = "default"
    """The evaluation scenes' task object (`ise.constants.APPEARANCES`): `default` (its metaworld materials, as
    every collected object) or `randomized` (one colour per scene, no material or texture: an appearance no
    training object has). Visual only (issue 23's unseen appearances: sweep this key)."""
    sampling_steps: int | None = Field(4, ge=1)
    """Sampler steps per plan; null: the model's `train.sampling_steps` (25, the paper's DDIM count).
    The `conditioning` stage plans with the same sampler."""
    solver: Literal[SOLVERS] = "dpmpp"
    """Sampler: DDIM (η = 0, the paper's) or DPM-Solver++ 2M (`SOLVERS`; needs `timestep_spacing: trailing`)."""
    guidance_scale: float | None = Field(None, ge=0.0)
    """Classifier-free guidance over the embedding, v_null + (1 + s)(v − v_null); null: the model's
    (`train.guidance_scale`)."""
    guidance_steps: int | None = Field(None, ge=0)
    """Guide only the first (noisiest) k sampler steps, where a plan's coarse layout is decided; the
    rest use the conditioned prediction alone, a single-batch network call (null: every step)."""
    timestep_spacing: Literal[SPACINGS] = "trailing"
    """Sampler timesteps: `leading` (the paper's: 96, 92, …, 0 at 25 steps) or `trailing` (from t = 99
    whatever the count; what few steps need; with ddim the count must divide the 100 timesteps)."""
    workers: int = Field(2, ge=1)
    """Parallel worker processes of the local backend (each runs torch with one thread); with Ray and
    no `ray_address`, the CPUs of the local Ray instance."""
    backend: Literal["local", "ray"] = "local"
    """Where trials run: `local` (a process pool on this machine) or `ray` (one Ray task per trial of
    a task, all variants of it; `pip install 'ise[ray]'`). Results, files and MLflow runs are the same."""
    ray_address: str | None = None
    """Ray cluster to join (e.g. `auto` or `ray://head:10001`); null starts a local instance. Its
    nodes need this repo installed and the data paths readable at the same paths."""
    gif_trials: int = Field(2, ge=0)
    """Trials per (variant, task) whose plans and executions are logged as GIFs to MLflow."""
    mlflow_experiment: str = Field("evaluate", min_length=1)
    """MLflow experiment of the evaluation runs."""

    @model_validator(mode="after")
    def _sampler_ok(self):
        problem = sampler_problem(self.solver, self.timestep_spacing)
        if problem:
            raise ValueError(problem)
        return self

    def sampler(self) -> dict:
        """The sampler keywords of :meth:`ise.planning.planner.Planner.plan` (and the module's sample)."""
        return {"steps": self.sampling_steps, "solver": self.solver, "spacing": self.timestep_spacing,
                "guidance_scale": self.guidance_scale, "guidance_steps": self.guidance_steps}

    def trials_of(self, variant: str) -> int:
        """T of ``variant``: its `n_trials_by_variant` entry, else `n_trials`."""
        return self.n_trials_by_variant.get(variant, self.n_trials)


@section("report")
class ReportParams(SectionModel):
    """The regenerated tables (`reports/tables/`): Table 1 and the runtime table beside the paper's."""

    variants: list[Variant] = Field(
        default_factory=lambda: ["cql", "bc", "avdc", "ours", "ours_refine", "ours_no_retrieval", "ours_no_rejection",
                                 "ours_posterior"],
        min_length=1)
    """Rows of Table 1, in order (the paper's: CQL, BC, AVDC, Ours (Refine), Ours)."""
    reference: Variant = "ours"
    """Normalised overall: each task's mean divided by this variant's mean (paper: ours = 1.00)."""
    pairs: list[tuple[Variant, Variant]] = Field(
        default_factory=lambda: [("avdc", "ours"), ("ours_no_retrieval", "ours"), ("ours_no_rejection", "ours"),
                                 ("ours_refine", "ours"), ("ours_posterior", "ours"), ("avdc", "ours_posterior")])
    """Paired differences a − b of replans per task over the trials both ran (same seeds and θ), with
    s.e., a sign test and whether they are separated at 2 s.e.; the first pair is also a row of Table 1.
    Pairs whose variants are not both in `variants` are skipped."""


class SweepAxis(SectionModel):
    """One ablation sweep: the setting it varies and the points it runs (each point a DVC stage of its own)."""

    key: str = Field(min_length=1)
    """What varies: `variant` (each value a method variant, the others' params as `evaluate` says) or an
    `evaluate.<field>` (each value that field's value, for `variant`)."""
    values: list[Union[bool, int, float, str]] = Field(min_length=1)
    """The points. The one equal to the `evaluate` section's setting (variant `ours` for `key: variant`)
    is the default point the others are normalised by; its trials are the evaluate stage's own."""
    variant: Variant = "ours"
    """The variant run at every point of an `evaluate.<field>` sweep (unused with `key: variant`)."""

    @model_validator(mode="after")
    def _key_ok(self):
        if self.key == "variant":
            bad = [v for v in self.values if v not in VARIANTS]
            if bad:
                raise ValueError(f"key: variant takes method variants ({', '.join(VARIANTS)}), got {bad}")
        elif not self.key.startswith("evaluate."):
            raise ValueError(f"key must be `variant` or `evaluate.<field>`, got {self.key!r}")
        else:
            field = self.key.split(".", 1)[1]
            if field not in EvaluateParams.model_fields or field in SWEEP_FIXED:
                allowed = sorted(set(EvaluateParams.model_fields) - SWEEP_FIXED)
                raise ValueError(f"{self.key!r} cannot be swept; evaluate fields that can: {', '.join(allowed)}")
            if len({str(v) for v in self.values}) != len(self.values):
                raise ValueError(f"values must be distinct (as the DVC stage names they become), got {self.values}")
            for v in self.values:  # each point must be a valid evaluate section
                try:
                    EvaluateParams.model_validate({field: v})
                except ValidationError as e:
                    raise ValueError(f"value {v!r} is not a valid {self.key}: {e.errors()[0]['msg']}") from None
        return self


SWEEP_FIXED = frozenset({"variants", "tasks", "n_trials", "n_trials_by_variant", "workers", "backend",
                         "ray_address", "gif_trials", "mlflow_experiment"})
"""`evaluate` fields a sweep cannot vary: they choose what runs where, not how a trial goes."""


@section("sweeps")
class SweepsParams(SectionModel):
    """Ablation sweeps (the paper's Figure 5 and Attract vs Reject): every point of every axis is a DVC
    stage `sweep_<axis>@<value>` (dvc.yaml's `matrix`, templated from `axes`), evaluated on the same
    seeds and θ as Table 1; `reports/tables/ablations.{md,tex,json}` holds them."""

    axes: dict[str, SweepAxis] = Field(default_factory=lambda: {
        "retrieval_rejection": SweepAxis(key="variant", values=["ours", "ours_no_retrieval", "ours_no_rejection", "avdc"]),
        "distance": SweepAxis(key="evaluate.reject_kernel", values=["l2", "features", "masked_l2", "dinov2"]),
        "n_candidates": SweepAxis(key="evaluate.n_candidates", values=[1, 2, 3, 4, 5]),
        "attract": SweepAxis(key="variant", values=["ours", "attract"])})
    """Sweep name → its axis. dvc.yaml has one matrix stage per name (tests/test_dvc.py checks both ways)."""
    n_trials: int = Field(15, ge=1)
    """T per (point, task); trial i has the seed and θ of Table 1's trial i (30 for the full-power sweep)."""
    tasks: list[Task] | None = None
    """Tasks of every point (null: `evaluate.tasks`)."""
    gif_trials: int = Field(0, ge=0)
    """Trials per (point, task) with GIFs in MLflow."""
    mlflow_experiment: str = Field("sweeps", min_length=1)
    """MLflow experiment of the sweeps' runs (tagged `sweep` and `point`)."""


@section("data_scale")
class DataScaleParams(SectionModel):
    """The data-scale ablation (the paper's 28 % vs 100 % table): a subset of the collection (every
    success kept, failures cut per task in the ratio of two collect presets), its own encode, train,
    baselines and evaluation. A separate pipeline (`experiments/data_scale/dvc.yaml`, run by `make
    data-scale`), not part of the default `dvc repro`; the report adds it to the ablations where its
    results exist (`reports/data_scale/`)."""

    full: Preset = "paper"
    """The collect preset whose failures per task count as 100 % (the paper's: 6000, 6000, 1560, 20, 20)."""
    cut: Preset = "paper28"
    """The preset whose failures per task the subset keeps, as a fraction of `full`'s (paper28: 1000,
    1000, 1300, 20, 20, so push and pick bar keep 1/6 of their failures, slide brick 5/6, box and faucet
    all)."""
    seed: int = Field(0, ge=0)
    """Which failures are kept (spread evenly over the objects, in a random order seeded by this)."""
    label: str = Field("28%", min_length=1)
    """The subset's point label in the ablation table and MLflow (`tags.point`)."""
    variants: list[Variant] = Field(default_factory=lambda: ["avdc", "ours", "bc", "cql"], min_length=1)
    """Variants evaluated on the subset's model and policies (100 %: the evaluate stage's results)."""
    n_trials: int = Field(30, ge=1)
    """T per (variant, task); trial i has the seed and θ of Table 1's trial i."""
    mlflow_experiment: str = Field("data_scale", min_length=1)
    """MLflow experiment of its evaluation runs (tagged `sweep` = data_scale, `point` = `label`)."""


LATENT_VARIANTS = ("pearl_ac", "hipmdp_ac", "pearl_ise", "hipmdp_ise")
"""The latent-context baselines (issue 25): the -AC policies and the -ISE variants that plan with their latent."""


@section("latent")
class LatentParams(SectionModel):
    """The latent-context baselines (issue 25; the paper's appendix table): HiP-MDP-AC and PEARL-AC as
    policies, HiP-MDP-ISE and PEARL-ISE as ours with their latent in place of retrieval, on Table 1's
    trials, beside the evaluate stage's ours (paired by seed). A pipeline of its own
    (`experiments/latent/dvc.yaml`, `make latent`), not part of the default `dvc repro`: its
    `latent_baselines` stage trains the -AC policies the variants need (the `baselines` section's settings)
    into `data/latent/baselines`, its `latent` stage evaluates them with the default model and every
    other `evaluate` setting; the report adds them to `reports/tables/appendix.*` where they exist."""

    variants: list[Literal[LATENT_VARIANTS]] = Field(default_factory=lambda: list(LATENT_VARIANTS), min_length=1)
    """Variants evaluated (each -ISE needs its -AC policy, trained whether or not the -AC row is run)."""
    n_trials: int = Field(30, ge=2)
    """T per (variant, task): Table 1's trials 0 … T − 1 (ours' T must be at least this for the pairing)."""
    gif_trials: int = Field(1, ge=0)
    """Trials per (variant, task) with GIFs in MLflow."""
    mlflow_experiment: str = Field("latent", min_length=1)
    """MLflow experiment of its evaluation runs (tagged `sweep` = latent)."""

    @property
    def algos(self) -> list[str]:
        """The -AC policies the variants need, in `LATENT_VARIANTS`' order."""
        need = {ISE_LATENTS.get(v, v) for v in self.variants}
        return [a for a in LATENT_VARIANTS if a in need]


@section("power")
class PowerParams(SectionModel):
    """Table 1's paired differences again at a larger T, on fresh seeds: a pipeline of its own
    (`experiments/power/dvc.yaml`, `make power`), not part of the default `dvc repro`. Its `power` stage runs
    `variants` on `tasks` at `n_trials` trials each, from `seed_start` (disjoint from Table 1's), with the
    default model and every other `evaluate` setting, and writes the paired differences `pairs`
    (`reports/power/summary.json`); the report adds them to `reports/tables/appendix.*` where they exist.
    Table 1 itself is unchanged: this is a second, independent measurement of the same pairs."""

    variants: list[Variant] = Field(default_factory=lambda: ["avdc", "ours", "ours_posterior"], min_length=2)
    """Variants evaluated (each pair's two must be among them)."""
    tasks: list[Task] = Field(default_factory=lambda: ["push_bar"], min_length=1)
    """Tasks (default: push bar, the one task whose avdc − ours Table 1 does not separate at T = 30)."""
    n_trials: int = Field(100, ge=2)
    """T per (variant, task): at Table 1's paired s.d. on push bar (5.4 replans), 100 trials separate a
    difference of 1.5 replans at 2 s.e. with ≈ 80 % power (30 trials: ≈ 30 %)."""
    seed_start: int = Field(800_000, ge=0)
    """First trial seed (trial i: seed_start + i, its θ drawn from it as Table 1's are; disjoint from
    collection, calibration, evaluation, conditioning and the other appendix experiments' seeds)."""
    pairs: list[tuple[Variant, Variant]] = Field(
        default_factory=lambda: [("avdc", "ours"), ("avdc", "ours_posterior"), ("ours_posterior", "ours")],
        min_length=1)
    """Paired differences a − b of replans per task (same seeds and θ), separated at 2 s.e."""
    gif_trials: int = Field(0, ge=0)
    """Trials per (variant, task) with GIFs in MLflow."""
    mlflow_experiment: str = Field("power", min_length=1)
    """MLflow experiment of its evaluation runs (tagged `sweep` = power)."""

    @model_validator(mode="after")
    def _pairs_among_variants(self) -> "PowerParams":
        missing = sorted({v for pair in self.pairs for v in pair} - set(self.variants))
        if missing:
            raise ValueError(f"power.pairs name {missing}, which power.variants {self.variants} lacks: add them "
                             "to power.variants or remove those pairs")
        return self


@section("appearance")
class AppearanceParams(SectionModel):
    """Retrieval under an unseen object appearance (issue 23; the paper's appendix table Random /
    ISE-Seen / ISE-Unseen): per task, fresh scenes, each with a wrong guess executed in the default and
    in a randomized object appearance (`ise.constants.APPEARANCES`; the same seed, θ and guess, so the
    same motion), the failure video retrieved against the training videos as the method does
    (`evaluate.tau`), and the retrieved θ's error. `ise/eval/appearance.py`; `reports/appearance/`."""

    n_trials: int = Field(200, ge=2)
    """Scenes per task (each gives one seen and one unseen query; the paper's table has ≥ 200)."""
    seed_start: int = Field(400_000, ge=0)
    """First scene seed (task i uses seed_start + 10 000 i + …; disjoint from collection, calibration,
    evaluation and conditioning seeds)."""
    workers: int = Field(2, ge=1)
    """Worker processes."""
    tasks: list[Task] = Field(default_factory=lambda: list(TASKS), min_length=1)
    """Tasks to measure."""
    mlflow_experiment: str = Field("appearance", min_length=1)
    """MLflow experiment of the measurement's run."""


@section("appearance_replans")
class AppearanceReplansParams(SectionModel):
    """Replanning with the task object in an unseen appearance (issue 23 part 3, beyond the paper's
    retrieval table): Table 1's trials (`evaluate.seed_start` + i, the same θ) of `variants` with
    `evaluate.appearance` set to `appearance` and every other evaluate setting as it is, the retrieval
    against the training videos (all in the default appearance); beside them the evaluate stage's
    trials of the same variants (`reports/eval`, the default appearance), paired by seed. A pipeline of
    its own (`experiments/appearance/dvc.yaml`, `make appearance-replans`), not part of the default
    `dvc repro`; the report adds it to `reports/tables/appendix.*` where its results exist."""

    variants: list[Variant] = Field(default_factory=lambda: ["ours", "avdc"], min_length=1)
    """Video variants to run (no policy baselines: they decide from the state, not from pixels)."""
    appearance: Appearance = "randomized"
    """The scenes' object appearance (`ise.constants.APPEARANCES`; not `default`: that is Table 1)."""
    n_trials: int = Field(30, ge=2)
    """T per (variant, task): trials 0 … T − 1 of Table 1 (its T must be at least this for the pairing)."""
    tasks: list[Task] | None = None
    """Tasks (null: `evaluate.tasks`)."""
    gif_trials: int = Field(1, ge=0)
    """Trials per (variant, task) with GIFs in MLflow."""
    mlflow_experiment: str = Field("appearance", min_length=1)
    """MLflow experiment of its runs (tagged `sweep` = appearance, `point` = the appearance)."""

    @model_validator(mode="after")
    def _video_variants(self):
        bad = [v for v in self.variants if v in BASELINE_ALGOS or v in ISE_LATENTS]
        if bad:
            raise ValueError(f"variants takes video variants without a trained policy, got {bad}: the policy "
                             "baselines decide from the state, not from pixels")
        if self.appearance == "default":
            raise ValueError("appearance: default is Table 1 itself; set an unseen one (randomized)")
        return self


NOISY_DISTANCES = ("none", *REJECT_KERNELS)
"""The noisy-background table's rows: `none` is ours without rejection (`ours_no_rejection`, one candidate),
the others `ours` with that `evaluate.reject_kernel`."""


@section("noisy_backgrounds")
class NoisyBackgroundsParams(SectionModel):
    """Replanning when pixels mislead (issue 24 part 1; the paper's appendix "noisy environments"): Table
    1's trials 0 … T − 1 of `tasks` with `evaluate.background` set to `background` (the table and floor
    repainted per scene; the object, the arm and the dynamics unchanged), `ours` once per rejection
    distance and the variants `beside`, every other evaluate setting as it is. A pipeline of its own
    (`experiments/noisy/dvc.yaml`, `make noisy-backgrounds`), not part of the default `dvc repro`; the
    report adds it to `reports/tables/appendix.*` where its results exist."""

    background: Background = "pixel_noise"
    """The scenes' background (`ise.constants.BACKGROUNDS`; not `plain`: that is Table 1)."""
    tasks: list[Task] = Field(default_factory=lambda: ["slide_brick", "open_box"], min_length=1)
    """Tasks (the paper's two)."""
    distances: list[Literal[NOISY_DISTANCES]] = Field(default_factory=lambda: list(NOISY_DISTANCES), min_length=1)
    """Rejection distances, one row each (`dinov2` runs where `evaluate.reject_weights` load, else its row
    says why not)."""
    beside: list[Variant] = Field(default_factory=lambda: ["avdc"])
    """Video variants run once on the same noisy scenes (no rejection distance of their own)."""
    n_trials: int = Field(30, ge=2)
    """T per (row, task)."""
    gif_trials: int = Field(1, ge=0)
    """Trials per (row, task) with GIFs in MLflow (the candidates on the noisy scene, then the execution)."""
    mlflow_experiment: str = Field("noisy_backgrounds", min_length=1)
    """MLflow experiment of its runs (tagged `sweep` = noisy_backgrounds, `point` = the row)."""

    @model_validator(mode="after")
    def _noisy_and_video(self):
        if self.background == "plain":
            raise ValueError("background: plain is Table 1 itself; set pixel_noise or uniform_noise")
        bad = [v for v in self.beside if v in BASELINE_ALGOS or v in ISE_LATENTS or v in ("ours", "ours_no_rejection")]
        if bad:
            raise ValueError(f"beside takes video variants other than the rows' own (ours, ours_no_rejection) and "
                             f"without a trained policy, got {bad}")
        return self


@section("triple_faucet")
class TripleFaucetParams(SectionModel):
    """Retrieval on three faucets in sequence over dataset sizes (issue 23; the paper's appendix table,
    exact-match rate at (successes, failures) = (2, 14) … (120, 840)): a collection of the extra task
    `turn_faucets`, every object tried with all 8 guesses, nested dataset sizes, fresh query scenes
    retrieved as the method does (`evaluate.tau`, the encode stage's encoder and PCA size). A separate
    pipeline (`experiments/triple_faucet/dvc.yaml`, run by `make triple-faucet`), not part of the default
    `dvc repro`; the report adds its table where its results exist. `ise/eval/triple_faucet.py`."""

    layouts: int = Field(15, ge=1)
    """Collected layouts; each holds the 8 modes as objects (15: the paper's largest size, 120 objects)."""
    sizes: list[int] = Field(default_factory=lambda: [2, 10, 40, 120], min_length=1)
    """Dataset sizes in objects (nested prefixes of the collection; n objects = (n, 7n) videos)."""
    n_queries: int = Field(640, ge=2)
    """Fresh query scenes (θ balanced over the 8 modes; the paper's 640)."""
    seed_start: int = Field(600_000, ge=0)
    """First query seed (disjoint from collection, calibration, evaluation, conditioning, appearance and
    the brick-table sweep seeds)."""
    order_seed: int = Field(0, ge=0)
    """Seeds the order of the modes within each layout, i.e. which objects the small sizes hold."""
    workers: int = Field(2, ge=1)
    """Worker processes (collection and queries)."""
    mlflow_experiment: str = Field("triple_faucet", min_length=1)
    """MLflow experiment of the measurement's run."""

    @model_validator(mode="after")
    def _sizes_fit(self):
        bad = [n for n in self.sizes if n < 1 or n > 8 * self.layouts]
        if bad:
            raise ValueError(f"sizes {bad} must lie in 1 .. {8 * self.layouts} (layouts × 8 modes objects)")
        if sorted(set(self.sizes)) != list(self.sizes):
            raise ValueError(f"sizes must be distinct and increasing, got {self.sizes}")
        return self

@section("door")
class DoorParams(SectionModel):
    """The push-or-pull door (issue 24 part 2; the paper's real-robot door, §5.6, simulated): the extra task
    `open_door`, its videos collected as the paper's (10 successes, 10 failures) plus held-out layouts,
    and its Action Module's threshold fitted on the training videos and measured on the held-out ones.
    Then its embeddings (`door_encode`), the joint model of the door's videos and the suite's
    (`door_train`) and single-episode replanning after an initial failure, ours against the naive planner
    (`door_eval`). A separate pipeline (`experiments/door/dvc.yaml`, run by `make door`), not part of the
    default `dvc repro`. `stages/door_*.py`; `reports/door/`."""

    layouts: int = Field(5, ge=1)
    """Training layouts; each holds both modes as objects, each object one failure (the other mode) and one
    success: 4 videos per layout (5: the paper's 20 door videos, 10 / 10)."""
    heldout_layouts: int = Field(10, ge=1)
    """Further layouts collected the same way, split `test`: no training reads them; the Action Module is
    measured on them."""
    workers: int = Field(2, ge=1)
    """Worker processes (collection, decoding)."""
    task_share: float = Field(0.4, gt=0.0, lt=1.0)
    """`door_train`: the door's share of the joint model's training draws (the suite's five split the
    rest equally): the paper's 40 % door, 60 % suite. Every other model param is the `train` section's."""
    train_steps: int | None = Field(None, ge=1)
    """`door_train`: optimiser steps of the joint model (null: the default model's, `train.max_steps`)."""
    first_frame_noise: float = Field(0.1, ge=0.0)
    """`door_eval`: σ of the Gaussian noise on the planner's first frame, per candidate (model units, frames
    in [−1, 1]: 0.1 ≈ 13 of 255 grey levels), `evaluate.first_frame_noise`. The paper adds noise to the
    first frame at inference and does not state its σ; this one is our choice."""
    n_candidates: int = Field(4, ge=1)
    """`door_eval`: ours' candidate plans per replan (the paper's n = 4)."""
    min_initial_failures: int = Field(100, ge=1)
    """`door_eval`: scenes whose attempt 0 (the shared null-embedding plan) failed, each one replanning
    episode per method: trials are added (by seed, resumable) until this many, up to `max_trials`."""
    n_trials: int = Field(200, ge=1)
    """`door_eval`: trials of the first round (seeds `seed_start` …); the stage adds trials while fewer
    than `min_initial_failures` of them failed at attempt 0."""
    max_trials: int = Field(400, ge=1)
    """`door_eval`: the most trials it runs to reach `min_initial_failures`."""
    seed_start: int = Field(700_000, ge=0)
    """`door_eval`: first scene seed (disjoint from collection, calibration and every other evaluation)."""
    gif_trials: int = Field(1, ge=0)
    """`door_eval`: trials per method with GIFs in MLflow."""
    mlflow_experiment: str = Field("door", min_length=1)
    """MLflow experiment of the door pipeline's runs."""

    @model_validator(mode="after")
    def _trials_fit(self):
        if self.max_trials < self.n_trials:
            raise ValueError(f"max_trials ({self.max_trials}) must be >= n_trials ({self.n_trials})")
        return self


# --- loading ---------------------------------------------------------------------------------------


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate keys (plain PyYAML silently keeps the last one)."""

    def construct_mapping(self, node: Any, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise ParamsError(f"duplicate key {key!r} at line {key_node.start_mark.line + 1}")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def default(name: str, key: str) -> Any:
    """The default of ``name.key`` as its params model declares it: the one place a default is written,
    which the library's own keyword defaults (``VideoDiffusionModule``, ``make_datamodule``) read, so that
    a model built in a notebook is the one the pipeline trains."""
    try:
        field = SECTIONS[name].model_fields[key]
    except KeyError:
        raise KeyError(f"no params field {name}.{key}") from None
    return field.get_default(call_default_factory=True)


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a params file into a plain dict (top level must be a mapping; an empty file is `{}`)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ParamsError(f"cannot read params file {path}: {e}") from e
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as e:
        raise ParamsError(f"{path}: invalid YAML: {e}") from e
    except ParamsError as e:
        raise ParamsError(f"{path}: {e}") from e
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ParamsError(f"{path}: top level must be a mapping of sections, got {type(data).__name__}")
    return data


def _check_sections(data: Mapping[str, Any], where: str) -> None:
    unknown = [k for k in data if k not in SECTIONS]
    if unknown:
        lines = [_unknown_section(str(k)) for k in unknown]
        raise ParamsError(f"{where}:\n  " + "\n  ".join(lines))


def load_params(path: str | Path, section: str | None = None) -> Any:
    """Load and validate a params file.

    Args:
        path: params YAML file (usually the repo's `params.yaml`, or `tests/params_smoke.yaml`).
        section: if given, return only that section's model (same as `load_section`).

    Returns:
        The section's model if `section` is given, else a dict section name → model for every
        registered section (sections absent from the file take their defaults).

    Raises:
        ParamsError: unknown section or key, wrong type or out-of-range value anywhere in the file.
    """
    if section is not None:
        return load_section(path, section)
    data = read_yaml(path)
    _check_sections(data, str(path))
    out: dict[str, Any] = {}
    errors: list[str] = []
    for name in SECTIONS:
        try:
            out[name] = parse_section(name, data.get(name))
        except ParamsError as e:
            errors.append(str(e))
    if errors:
        raise ParamsError(f"{path}:\n  " + "\n  ".join("\n  ".join(e.splitlines()) for e in errors))
    return out


@typing.overload
def load_section(path: str | Path, name: type[T]) -> T: ...
@typing.overload
def load_section(path: str | Path, name: str) -> Any: ...


def load_section(path: str | Path, name: str | type) -> Any:
    """Load one section of a params file into its model.

    Args:
        path: params YAML file.
        name: the section's name (a key of `SECTIONS`) or its registered model; passing the class,
            `load_section(path, CalibrateParams)`, gives type checkers the return type.

    Every top-level name in the file must be a known section, so that a misspelt section is an error
    rather than silently ignored; only section `name` is validated in depth.

    Raises:
        ParamsError: `name` is not a registered section, or the file or section is invalid.
    """
    if isinstance(name, type):
        names = [k for k, cls in SECTIONS.items() if cls is name]
        if not names:
            raise ParamsError(f"{name.__name__} is not a registered params section; known: {', '.join(SECTIONS)}")
        name = names[0]
    if name not in SECTIONS:
        raise ParamsError(_unknown_section(name))
    data = read_yaml(path)
    _check_sections(data, str(path))
    try:
        return parse_section(name, data.get(name))
    except ParamsError as e:
        raise ParamsError(f"{path}:\n  " + "\n  ".join(str(e).splitlines())) from None


def parse_section(name: str, data: Mapping[str, Any] | None) -> Any:
    """Validate the raw mapping of section `name` (None = all defaults) and build its model."""
    if name not in SECTIONS:
        raise ParamsError(_unknown_section(name))
    cls = SECTIONS[name]
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ParamsError(f"{name}: expected a mapping of keys ({', '.join(cls.model_fields)}), {_got(data)}")
    try:
        return _validate(cls, data)
    except ValidationError as e:
        raise ParamsError("\n".join(_explain(cls, name, err) for err in e.errors())) from None


def _validate(cls: type[T], data: Any) -> T:
    """`cls.model_validate(data)`, with YAML's two gaps in strict mode bridged: where pydantic rejects a
    numeric string as a float (YAML 1.1 reads `1e-4` as a string) or a list as a tuple (YAML has no
    tuples), convert that value and validate again."""
    while True:
        try:
            return cls.model_validate(data)
        except ValidationError as e:
            fixed = data
            for err in e.errors():
                value = _yaml_fix(err["type"], err["input"])
                if value is not _NO_FIX:
                    try:
                        fixed = _replace_at(fixed, err["loc"], value)
                    except LookupError:  # a location through a union's member tag: leave the error
                        pass
            if fixed is data:
                raise
            data = fixed


_NO_FIX = object()


def _yaml_fix(kind: str, value: Any) -> Any:
    if kind == "float_type" and isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return _NO_FIX
    if kind == "tuple_type" and isinstance(value, list):
        return tuple(value)
    return _NO_FIX


def _replace_at(data: Any, loc: tuple[int | str, ...], value: Any) -> Any:
    """A copy of nested mappings / lists `data` with the item at `loc` replaced by `value`."""
    if not loc:
        return value
    head, rest = loc[0], loc[1:]
    if isinstance(data, Mapping) and head in data:
        return {**data, head: _replace_at(data[head], rest, value)}
    if isinstance(data, (list, tuple)) and isinstance(head, int) and 0 <= head < len(data):
        items = list(data)
        items[head] = _replace_at(items[head], rest, value)
        return type(data)(items)
    raise LookupError(loc)


# --- error messages --------------------------------------------------------------------------------

_EXPECTED = {
    "int_type": "int", "int_parsing": "int", "int_from_float": "int",
    "float_type": "float", "float_parsing": "float",
    "bool_type": "bool (true/false)", "bool_parsing": "bool (true/false)",
    "string_type": "str",
    "list_type": "a list", "tuple_type": "a list",
    "dict_type": "a mapping",
}
"""pydantic error type → what the message says was expected."""


def _explain(cls: type[BaseModel], name: str, err: Mapping[str, Any]) -> str:
    """One pydantic error as `<dotted key>: <what is wrong with the value>; <what is allowed>`."""
    loc, kind, value = tuple(err["loc"]), err["type"], err.get("input")
    path = name + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in loc)
    tp, meta = _annotation_at(cls, loc)
    if kind == "extra_forbidden":
        parent, _ = _annotation_at(cls, loc[:-1])
        keys = list(parent.model_fields) if _is_model(parent) else []
        return (f"{path}: unknown key (value {_fmt(value)}){_suggest(str(loc[-1]), keys)}"
                f"Allowed keys: {', '.join(keys)}")
    if kind == "missing":
        return f"{path}: missing required key"
    if kind in ("model_type", "model_attributes_type", "dict_type") and _is_model(tp):
        return f"{path}: expected a mapping of keys ({', '.join(tp.model_fields)}), {_got(value)}"
    if kind in _EXPECTED:
        of = f" ({_type_name(tp)})" if kind in ("list_type", "tuple_type", "dict_type") and tp is not None else ""
        return f"{path}: expected {_EXPECTED[kind]}{of}, {_got(value)}"
    if kind == "literal_error":
        allowed = typing.get_args(tp) if typing.get_origin(tp) is Literal else ()
        options = ", ".join(_fmt(a) for a in allowed) if allowed else err["ctx"]["expected"]
        return f"{path}: {_fmt(value)} is not allowed{_suggest(str(value), allowed)}Allowed: {options}"
    if kind in ("greater_than_equal", "greater_than", "less_than_equal", "less_than"):
        if tp is float and isinstance(value, (int, float)):
            value = float(value)
        return f"{path}: {_fmt(value)} is out of range; allowed: {type(value).__name__} in {_bounds(meta)}"
    if kind in ("too_short", "too_long", "string_too_short", "string_too_long"):
        args = typing.get_args(tp)
        if typing.get_origin(tp) is tuple and args and args[-1] is not Ellipsis:
            return f"{path}: expected {len(args)} items, got {len(value)}: {_fmt(value)}"
        ctx = err["ctx"]
        bound = f"at least {ctx['min_length']}" if "short" in kind else f"at most {ctx['max_length']}"
        return f"{path}: {_fmt(value)} has length {len(value)}; allowed: length {bound}"
    message = err["msg"].removeprefix("Value error, ")
    return f"{path}: {message}" if kind == "value_error" else f"{path}: {message}, {_got(value)}"


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _annotation_at(cls: type[BaseModel], loc: tuple[int | str, ...]) -> tuple[Any, list[Any]]:
    """The type at `loc` inside model `cls` and its constraints (`annotated_types.Ge`, ...); None if
    `loc` passes through something other than a model, list, tuple or dict."""
    tp, meta = cls, []
    for part in loc:
        tp, meta = _unwrap(tp, meta)
        origin, args = typing.get_origin(tp), typing.get_args(tp)
        if _is_model(tp) and part in tp.model_fields:
            field = tp.model_fields[part]
            tp, meta = field.annotation, list(field.metadata)
        elif origin in (list, tuple) and isinstance(part, int) and args:
            homogeneous = origin is list or args[-1] is Ellipsis
            tp, meta = (args[0] if homogeneous else args[part] if part < len(args) else None), []
        elif origin is dict and args:
            tp, meta = args[1], []
        else:
            return None, []
    return _unwrap(tp, meta)


def _unwrap(tp: Any, meta: list[Any]) -> tuple[Any, list[Any]]:
    """Strip `Annotated[...]` (collecting its constraints) and `X | None`."""
    while True:
        origin = typing.get_origin(tp)
        if origin is Annotated:
            base, *extra = typing.get_args(tp)
            meta = meta + [m for e in extra for m in (e.metadata if isinstance(e, FieldInfo) else [e])]
            tp = base
        elif origin in (Union, types.UnionType):
            options = [a for a in typing.get_args(tp) if a is not type(None)]
            if len(options) != 1:
                return tp, meta
            tp = options[0]
        else:
            return tp, meta


def _type_name(tp: Any) -> str:
    """`list[str]`, `dict[str, float]`, `int | None`: a type as the YAML author thinks of it."""
    tp, _ = _unwrap(tp, [])
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is Literal:
        return type(args[0]).__name__
    if origin in (Union, types.UnionType):
        return " | ".join(_type_name(a) for a in args)
    if origin is not None:
        return f"{origin.__name__}[{', '.join('...' if a is Ellipsis else _type_name(a) for a in args)}]"
    return getattr(tp, "__name__", str(tp))


def _bounds(meta: list[Any]) -> str:
    """`[lo, hi]` from `ge`/`le` constraints (`(`/`)` for `gt`/`lt`), `-inf`/`inf` when unbounded."""
    lo, hi, left, right = "-inf", "inf", "[", "]"
    for m in meta:
        if getattr(m, "ge", None) is not None:
            lo, left = m.ge, "["
        if getattr(m, "gt", None) is not None:
            lo, left = m.gt, "("
        if getattr(m, "le", None) is not None:
            hi, right = m.le, "]"
        if getattr(m, "lt", None) is not None:
            hi, right = m.lt, ")"
    return f"{left}{lo}, {hi}{right}"


def _unknown_section(name: str) -> str:
    return f"{name}: unknown section{_suggest(name, SECTIONS)}Known sections: {', '.join(SECTIONS)}"


def _suggest(key: str, allowed: Any) -> str:
    close = difflib.get_close_matches(key, [str(a) for a in allowed], n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}? " if close else ". "


def _fmt(value: Any) -> str:
    text = repr(list(value) if isinstance(value, tuple) else value)  # YAML writes sequences as lists
    return text if len(text) <= 80 else text[:77] + "..."


def _got(value: Any) -> str:
    kind = "list" if isinstance(value, tuple) else type(value).__name__
    return f"got {kind} {_fmt(value)}"


# --- documentation ---------------------------------------------------------------------------------


def field_docs(cls: type[BaseModel]) -> dict[str, str]:
    """The docstring under each field of a section (pydantic's field `description`), by field name."""
    return {name: f.description for name, f in cls.model_fields.items() if f.description}
