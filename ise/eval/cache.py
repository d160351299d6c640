"""Which setting a finished trial belongs to: the evaluate stage's (and the sweeps') trial cache.

Finished trials are kept in ``<state root>/<hash of their setting>/`` (``data/eval``, persist), so an
interrupted run resumes after its last finished trial and runs with other params (ablations, sweep
points) keep their own trials. The video variants' setting covers the evaluate and action params,
the model and upsampler, the action calibration and every file a trial can execute
(:func:`ise.deps.code_sha1`: the import walk that checks dvc.yaml's deps, so an edit anywhere on that
path reruns the trials). The bc / cql variants (policies from `data/baselines`, no video model) keep
theirs apart, keyed by M, the seeds, the policies and the code a policy trial executes, so retraining a
baseline does not rerun the video variants' trials or the other way round.

This module is not on a trial's path (the walk from :data:`VIDEO_TRIAL_CODE` does not reach it).
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
from pathlib import Path

from ise.baselines import LATENT_ALGOS, train_hint
from ise.baselines.train import LATENT_FILE, MODEL_FILE
from ise.constants import CKPT_FILE
from ise.deps import ROOT, code_sha1

log = logging.getLogger(__name__)

VIDEO_TRIAL_CODE = ("ise/eval/evaluate.py",)
"""Where the video variants' trials start (the walk from it reaches the planner, retrieval, rejection,
the action module, the envs and the baselines' policy trial that shares the module)."""
POLICY_TRIAL_CODE = ("ise/baselines/policy.py",)
"""Where a bc / cql trial starts (ise/eval/evaluate.py only dispatches it: its own file is added)."""

_NOT_A_SETTING = ("variants", "tasks", "workers", "gif_trials", "n_trials", "n_trials_by_variant", "backend",
                  "ray_address", "mlflow_experiment")
"""evaluate params that choose what runs where, not how a trial goes (also what a sweep cannot vary)."""


def video_setting(p, action, models: Path, weights: str | None = None, calibration: Path | None = None) -> dict:
    """What changes the video variants' results: trials are kept per hash of it. ``weights``: the
    encode stage's (the retrieval encoder's, with `encode.encoder` other than `pixels`). ``calibration``:
    the Action Module's constants the trials decode with (None: the committed ``ise/action/calibration.json``)."""
    setting = {k: v for k, v in p.model_dump().items() if k not in _NOT_A_SETTING}
    # read by one kernel only: the other kernels' hashes do not depend on them
    if p.reject_kernel not in ("masked_l2", "masked_features"):
        setting.pop("mask_dilate")
    if p.reject_kernel != "dinov2":
        setting.pop("reject_weights")
    if not p.first_frame_noise:  # off: the setting of the trials run before the option existed
        setting.pop("first_frame_noise")
    setting["action"] = action.model_dump()
    if weights is not None:  # absent for the offline pixels encoder, so that its hash does not depend on it
        setting["encode_weights"] = weights
    setting["model_sha1"] = file_sha1(models / "video" / CKPT_FILE)  # a retrained model starts afresh
    if p.upsample:
        setting["upsampler_sha1"] = file_sha1(models / "upsampler" / CKPT_FILE)
    from ise.action import CALIBRATION_PATH

    setting["action_calibration_sha1"] = hashlib.sha1(Path(calibration or CALIBRATION_PATH).read_bytes()).hexdigest()
    # every file a video trial can execute (the import walk dvc.yaml's deps are checked with): an edit on
    # that path, ise/distances.py included, must not reuse old trials
    setting["code_sha1"] = code_sha1(VIDEO_TRIAL_CODE)
    return setting


MEMO_KEYS = ("upsample", "first_frame_noise", "sampling_steps", "solver", "timestep_spacing", "guidance_scale",
             "guidance_steps", "action", "model_sha1", "upsampler_sha1", "action_calibration_sha1", "code_sha1")
"""The parts of a video setting that plans and executions depend on beyond their memo key
(:mod:`ise.planning.memo`: the key holds the scene, the states, n and the seed)."""


def memo_namespace(setting: dict) -> str:
    """The memo namespace of a video setting (:func:`video_setting`): its :data:`MEMO_KEYS` and what the
    numbers depend on here (torch, MuJoCo, the CPU's instruction set and whether it runs bf16 natively,
    which turns on bf16 plans: plans computed on another CPU differ in their last bits)."""
    import mujoco
    import torch

    from ise.models.precision import native_bf16

    ns = {k: setting.get(k) for k in MEMO_KEYS}
    ns["platform"] = {"torch": torch.__version__, "mujoco": mujoco.__version__,
                      "cpu": torch.backends.cpu.get_cpu_capability(), "bf16": native_bf16()}
    return setting_hash(ns)


MEMO_KEEP = 3
"""Memo namespaces kept under a memo root: the one in use and the most recently used others (a full
default run fills ~0.7 GB; every edit on a trial's code starts a new namespace)."""


def with_memo(paths: dict, setting: dict) -> dict:
    """``paths`` with the memo namespace of ``setting`` where ``paths["memo"]`` names a memo root; marks
    the namespace used and prunes the root to :data:`MEMO_KEEP` namespaces (:func:`prune_memo`)."""
    if not paths.get("memo"):
        return paths
    ns = memo_namespace(setting)
    root = Path(paths["memo"])
    (root / ns).mkdir(parents=True, exist_ok=True)
    (root / ns / ".used").touch()
    prune_memo(root, ns)
    return {**paths, "memo_namespace": ns}


def prune_memo(root: Path, current: str, keep: int = MEMO_KEEP) -> list[str]:
    """Delete the namespaces under ``root`` beyond the ``keep`` − 1 most recently used besides ``current``
    (a cache: a deleted entry is recomputed when a run needs it again); the names deleted, logged."""
    def used(d: Path) -> float:
        mark = d / ".used"
        return (mark if mark.exists() else d).stat().st_mtime

    others = sorted((d for d in root.iterdir() if d.is_dir() and d.name != current), key=used, reverse=True)
    gone = []
    for d in others[max(0, keep - 1):]:
        size = sum(f.stat().st_size for f in d.rglob("*") if f.is_file())
        shutil.rmtree(d, ignore_errors=True)
        log.info("memo: removed the namespace %s (%.0f MB, last used by an older setting or code)", d, size / 1e6)
        gone.append(d.name)
    return gone


def policy_setting(p, policies: list[str], baselines: Path) -> dict:
    """What changes the policies' results (bc, cql, pearl_ac, hipmdp_ac): M, the trial seeds, the trained policies (a retrained one
    starts afresh) and the code a policy trial executes; the video model, the action module and the
    planning params play no part."""
    setting = {"kind": "policy", "max_attempts": p.max_attempts, "seed_start": p.seed_start, "policies": {},
               "code_sha1": code_sha1(POLICY_TRIAL_CODE),
               "dispatch_sha1": hashlib.sha1((ROOT / "ise/eval/evaluate.py").read_bytes()).hexdigest()}
    for algo in policies:
        for task in p.tasks:
            d = baselines / algo / task
            # bc / cql: d3rlpy's model.d3; pearl_ac / hipmdp_ac: latent.pt (and HiP-MDP's d3rlpy policy.d3)
            files = [d / LATENT_FILE, d / "policy.d3"] if algo in LATENT_ALGOS else [d / MODEL_FILE]
            if not files[0].exists():
                raise SystemExit(f"the {algo} policy {files[0]} is missing: {train_hint(algo, task)}")
            h = hashlib.sha1()
            for f in files:
                if f.exists():
                    h.update(f.read_bytes())
            setting["policies"][f"{algo}/{task}"] = h.hexdigest()
    return setting


def file_sha1(path: Path) -> str:
    if not path.exists():
        raise SystemExit(f"{path} is missing: run `dvc repro train`")
    return hashlib.sha1(path.read_bytes()).hexdigest()


def setting_hash(setting: dict) -> str:
    return hashlib.sha1(json.dumps(setting, sort_keys=True).encode()).hexdigest()[:10]


def state_dir(root: Path, setting: dict) -> Path:
    """``root/<hash of setting>/``, so an ablation (`dvc exp run -S evaluate.tau=0.3`) never mixes with or
    overwrites another's trials."""
    state = root / setting_hash(setting)
    state.mkdir(parents=True, exist_ok=True)
    (state / "params.json").write_text(json.dumps(setting, indent=1, sort_keys=True) + "\n")
    log.info("finished trials of this setting: %s", state)
    return state
