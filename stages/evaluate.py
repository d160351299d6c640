"""DVC stage `evaluate`: closed-loop replanning trials per method variant and task (design §2, §5).

Usage: python stages/evaluate.py --params params.yaml --models data/models --embeddings data/embeddings \
           --raw data/raw --baselines data/baselines --state data/eval --out reports/eval

Writes `reports/eval/<variant>/<task>.json` (replans_mean, replans_sem, success_rate, n_trials,
unsolved, seconds_per_replan by component, success_within_k, per-trial replans, solved, seeds and time
to first success) and `reports/eval/summary.json`; logs an
MLflow parent run per (variant, task) with a child run per trial (GIFs for the first trials). Finished
trials are kept in `data/eval/<setting hash>/` (persist): an interrupted run resumes after the last
finished trial, and runs with other params (ablations) keep their own trials. The setting hashed
covers the evaluate and action params, the model and upsampler, the action calibration and every
file a trial can execute (``ise.deps.code_sha1``: the import walk that checks dvc.yaml's deps, so
an edit anywhere on that path reruns the trials). The bc / cql variants (policies from
`data/baselines`, no video model) keep theirs apart, keyed by M, the seeds, the policies and the
code a policy trial executes, so retraining a baseline does not rerun the video variants' trials or
the other way round.
`evaluate.backend: ray` runs the trials as Ray tasks with the same results.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import os
import time
from pathlib import Path

from ise.baselines.train import MODEL_FILE
from ise.constants import CKPT_FILE
from ise.deps import ROOT, code_sha1
from ise.eval.evaluate import evaluate_all
from ise.params import BASELINE_ALGOS, load_section
from ise.tracking import stop_on_sigterm

log = logging.getLogger("evaluate")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--models", default="data/models")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--baselines", default="data/baselines")
    parser.add_argument("--state", default="data/eval")
    parser.add_argument("--out", default="reports/eval")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()  # a kill ends this stage's MLflow runs KILLED, not RUNNING
    p = load_section(args.params, "evaluate")
    action = load_section(args.params, "action")
    weights = load_section(args.params, "encode").weights
    log.info("params: %s", p.model_dump())
    paths = {"models": args.models, "embeddings": args.embeddings, "raw": args.raw, "weights": weights,
             "baselines": args.baselines}
    policies = [v for v in p.variants if v in BASELINE_ALGOS]  # bc / cql: no video model, their own setting
    plans = [v for v in p.variants if v not in policies]
    t0 = time.perf_counter()
    summaries = {}
    if plans:
        state = _state_dir(Path(args.state), _video_setting(p, action, Path(args.models), weights))
        summaries.update(evaluate_all(p.model_copy(update={"variants": plans}), action, paths, state, Path(args.out)))
    if policies:
        state = _state_dir(Path(args.state), _policy_setting(p, policies, Path(args.baselines)))
        summaries.update(evaluate_all(p.model_copy(update={"variants": policies}), action, paths, state, Path(args.out)))
    summaries = {v: summaries[v] for v in p.variants}
    brief = {v: {t: {k: s[k] for k in ("replans_mean", "replans_sem", "success_rate", "n_trials")}
                 for t, s in ts.items()} for v, ts in summaries.items()}
    out = {"results": brief, "stage_seconds": round(time.perf_counter() - t0, 1)}
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "summary.json").write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    log.info("wrote %s", Path(args.out) / "summary.json")


def _video_setting(p, action, models: Path, weights: str | None = None) -> dict:
    """What changes the video variants' results: trials are kept per hash of it. ``weights``: the
    encode stage's weights (DINOv2's decide which plans are rejected with `reject_kernel: dinov2`)."""
    setting = {k: v for k, v in p.model_dump().items() if k not in ("variants", "tasks", "workers", "gif_trials",
                                                                     "n_trials", "n_trials_by_variant", "backend",
                                                                     "ray_address", "mlflow_experiment")}
    setting["action"] = action.model_dump()
    if p.reject_kernel == "dinov2":  # absent for l2, so that an l2 setting's hash does not depend on it
        setting["reject_weights"] = weights
    setting["model_sha1"] = _file_sha1(models / "video" / CKPT_FILE)  # a retrained model starts afresh
    if p.upsample:
        setting["upsampler_sha1"] = _file_sha1(models / "upsampler" / CKPT_FILE)
    from ise.action import CALIBRATION_PATH

    setting["action_calibration_sha1"] = hashlib.sha1(Path(CALIBRATION_PATH).read_bytes()).hexdigest()
    # every file a video trial can execute (the import walk dvc.yaml's deps are checked with): an edit on
    # that path, ise/distances.py included, must not reuse old trials
    setting["code_sha1"] = code_sha1(VIDEO_TRIAL_CODE)
    return setting


VIDEO_TRIAL_CODE = ("ise/eval/evaluate.py",)
"""Where the video variants' trials start (the walk from it reaches the planner, retrieval, rejection,
the action module, the envs and the baselines' policy trial that shares the module)."""
POLICY_TRIAL_CODE = ("ise/baselines/policy.py",)
"""Where a bc / cql trial starts (ise/eval/evaluate.py only dispatches it: its own file is added)."""


def _file_sha1(path: Path) -> str:
    if not path.exists():
        raise SystemExit(f"{path} is missing: run `dvc repro train`")
    return hashlib.sha1(path.read_bytes()).hexdigest()


def _policy_setting(p, policies: list[str], baselines: Path) -> dict:
    """What changes the bc / cql results: M, the trial seeds, the trained policies (a retrained one
    starts afresh) and the code a policy trial executes; the video model, the action module and the
    planning params play no part."""
    setting = {"kind": "policy", "max_attempts": p.max_attempts, "seed_start": p.seed_start, "policies": {},
               "code_sha1": code_sha1(POLICY_TRIAL_CODE),
               "dispatch_sha1": hashlib.sha1((ROOT / "ise/eval/evaluate.py").read_bytes()).hexdigest()}
    for algo in policies:
        for task in p.tasks:
            model = baselines / algo / task / MODEL_FILE
            if not model.exists():
                raise SystemExit(f"the {algo} policy {model} is missing: run `dvc repro baselines` with {algo} in "
                                 f"baselines.algos and {task} in baselines.tasks")
            setting["policies"][f"{algo}/{task}"] = hashlib.sha1(model.read_bytes()).hexdigest()
    return setting


def _state_dir(root: Path, setting: dict) -> Path:
    """``root/<hash of setting>/``, so an ablation (`dvc exp run -S evaluate.tau=0.3`) never mixes with or
    overwrites another's trials."""
    blob = json.dumps(setting, sort_keys=True)
    state = root / hashlib.sha1(blob.encode()).hexdigest()[:10]
    state.mkdir(parents=True, exist_ok=True)
    (state / "params.json").write_text(json.dumps(setting, indent=1, sort_keys=True) + "\n")
    log.info("finished trials of this setting: %s", state)
    return state


if __name__ == "__main__":
    main()
