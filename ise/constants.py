"""Names defined once: the suite's tasks, the evaluation's metric keys, file names the stages share,
MLflow's store defaults.

Stages receive their paths through `cmd` in dvc.yaml (docs/design.md §S rule 2); what is here are
the names several modules must spell the same way.
"""

from __future__ import annotations

from typing import Final, Literal

# --- tasks (docs/design.md §3) ---------------------------------------------------------------------

Task = Literal["push_bar", "pick_bar", "slide_brick", "open_box", "turn_faucet"]
TASKS: Final[tuple[str, ...]] = ("push_bar", "pick_bar", "slide_brick", "open_box", "turn_faucet")
AnyTask = Literal["push_bar", "pick_bar", "slide_brick", "open_box", "turn_faucet", "turn_faucets", "open_door"]
"""A suite task or an extra one (what the calibrate stage takes)."""
EXTRA_TASKS: Final[tuple[str, ...]] = ("turn_faucets", "open_door")
"""Tasks beyond the suite's five (issue 23's three faucets, issue 24's push-or-pull door): built by ``ise.envs.make_env`` like the five, not
in any stage's default task list."""
ALL_TASKS: Final[tuple[str, ...]] = TASKS + EXTRA_TASKS
"""Every task ``make_env`` builds, in the order that numbers them (collection seeds ``index · 10 000 + layout``)."""

DISCRETE_TASKS: Final[tuple[str, ...]] = ("open_box", "turn_faucet")
"""Tasks whose hidden parameter θ is one of two modes (the others' θ is a real number)."""


def task_index(task: str) -> int:
    """The task's id in the video model (its task token) and in collection seeds: its place in
    :data:`ALL_TASKS`, so the suite's five keep ids 0 … 4 and an extra task trained beside them (the
    door) takes its own."""
    if task not in ALL_TASKS:
        raise ValueError(f"unknown task {task!r}: choose from {list(ALL_TASKS)}")
    return ALL_TASKS.index(task)


Background = Literal["plain", "pixel_noise", "uniform_noise"]
BACKGROUNDS: Final[tuple[str, ...]] = ("plain", "pixel_noise", "uniform_noise")
"""The scenes' table and floor textures (`ise.envs.base`): ``plain``, metaworld's wood (what the data is
collected on); ``pixel_noise``, every texel drawn uniformly in [0, 255]³ per scene; ``uniform_noise``, each
texture one colour drawn uniformly per scene (the paper's "pixel-level noise; uniform noise"). Visual only."""
APPEARANCE_ROWS: Final[tuple[str, ...]] = ("random", "seen", "unseen")
"""The unseen-appearance table's rows (`ise/eval/appearance.py`): a uniformly drawn training object, the
default appearance, a randomized one."""
Appearance = Literal["default", "randomized"]
APPEARANCES: Final[tuple[str, ...]] = ("default", "randomized")
"""The task object's look (`ise.envs.base`): ``default``, metaworld's materials (every collected object);
``randomized``, per scene its visible geoms lose their material and texture and take one colour drawn
uniformly in HSV (saturation ≥ 0.5, value ≥ 0.35): an appearance no training object has. Visual only."""

ISE_LATENTS: Final[dict[str, str]] = {"pearl_ise": "pearl_ac", "hipmdp_ise": "hipmdp_ac"}
"""The -ISE variants (the paper's PEARL-ISE, HiP-MDP-ISE) → the latent-context policy whose latent, mapped into
the state-embedding space, conditions the planner in place of retrieval (``ise.baselines.latent.LatentEmbedding``)."""

# --- evaluation metric keys (docs/design.md §5, §7) -------------------------------------------------

REPLANS_MEAN: Final = "replans_mean"
REPLANS_SEM: Final = "replans_sem"
SUCCESS_RATE: Final = "success_rate"
SECONDS_PER_REPLAN: Final = "seconds_per_replan"
SECONDS_COMPONENTS: Final[tuple[str, ...]] = ("retrieve", "refine", "sampler", "upsample", "reject", "action",
                                             "encode", "policy", "execute", "total")
"""Keys of `seconds_per_replan`, in table order (docs/design.md §5): `sampler` is the diffusion sampler's
time (DDIM or DPM-Solver++, `evaluate.solver`); `total` is the planning time (execution excluded)."""

CONDITIONS: Final = ("null", "own", "cross")
"""The conditioning measurement's embeddings: the null token, the object's own, a same-θ training object's."""

# --- index columns (docs/design.md §7: one row per episode of data/raw/index.parquet) ---------------

INDEX_COLUMNS: Final[tuple[str, ...]] = (
    "task", "object_id", "attempt", "hidden", "guess", "success", "length", "seed", "split", "shard", "key",
)

# --- files ----------------------------------------------------------------------------------------

PARAMS_FILE: Final = "params.yaml"
DVC_FILE: Final = "dvc.yaml"
CKPT_FILE: Final = "last.ckpt"
"""The checkpoint the train stage writes (and resumes from) in `data/models/video/` and `data/models/upsampler/`."""

# --- MLflow (docs/design.md §7) ---------------------------------------------------------------------

MLFLOW_DB: Final = "mlflow.db"
"""The default sqlite store at the repo root (`ise.tracking.tracking_uri()` makes the path absolute)."""
MLFLOW_ARTIFACTS_DIR: Final = "mlartifacts"
MLFLOW_URI_ENV: Final = "MLFLOW_TRACKING_URI"
