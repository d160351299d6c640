"""What an evaluating stage does with its params: the video variants and the bc / cql policies in their
own trial caches, then `summary.json`. Shared by the evaluate stage and the stages that
rerun its trials in another setting (`stages/evaluate.py`, `stages/data_scale.py`, `stages/sweep.py`,
`stages/appearance_replans.py`, `stages/noisy_backgrounds.py`).

This module is not on a trial's path (nothing :data:`ise.eval.cache.VIDEO_TRIAL_CODE` reaches imports it).
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

from ise.action import check_fitted_data
from ise.constants import ISE_LATENTS
from ise.data.index import read_index
from ise.encoders import make_encoder
from ise.encoders.base import WeightsNotFoundError
from ise.eval.cache import policy_setting, state_dir, video_setting, with_memo
from ise.eval.evaluate import evaluate_all
from ise.params import BASELINE_ALGOS

log = logging.getLogger(__name__)


def evaluate_variants(p, action, paths: dict, state_root: Path, out: Path, tags: dict[str, str] | None = None) -> dict:
    """Run ``p.variants`` × ``p.tasks`` (finished trials kept under ``state_root/<setting hash>/``) and write
    ``out/<variant>/<task>.json`` and ``out/summary.json`` (per variant and task: replans mean ± s.e.,
    success rate, T; the action calibration's check; the seconds). ``paths``: models, embeddings, raw,
    weights (the encode stage's), baselines, and optionally calibration (the Action Module's constants,
    else the committed ones) and memo (the root of the plan and execution
    memo shared with other runs, :mod:`ise.planning.memo`). Returns the summary."""
    policies = [v for v in p.variants if v in BASELINE_ALGOS]  # bc / cql: no video model, their own setting
    ise = [v for v in p.variants if v in ISE_LATENTS]  # video variants that also read a trained policy
    plans = [v for v in p.variants if v not in policies and v not in ise]
    t0 = time.perf_counter()
    check = calibration_check(Path(paths["raw"]), paths.get("calibration"))
    summaries = {}
    if plans or ise:
        setting = video_setting(p, action, Path(paths["models"]), paths["weights"], paths.get("calibration"))
    if plans:
        summaries.update(evaluate_all(p.model_copy(update={"variants": plans}), action, with_memo(paths, setting),
                                      state_dir(state_root, setting), out, tags))
    if ise:  # their trials are kept apart, also keyed by the policies: retraining one reruns only these
        latent = policy_setting(p.model_copy(update={"variants": ise}), sorted({ISE_LATENTS[v] for v in ise}),
                                Path(paths["baselines"]))
        ise_setting = {**setting, "latent_policies": latent["policies"]}
        summaries.update(evaluate_all(p.model_copy(update={"variants": ise}), action, with_memo(paths, setting),
                                      state_dir(state_root, ise_setting), out, tags))
    if policies:
        state = state_dir(state_root, policy_setting(p, policies, Path(paths["baselines"])))
        summaries.update(evaluate_all(p.model_copy(update={"variants": policies}), action, paths, state, out, tags))
    summaries = {v: summaries[v] for v in p.variants}
    brief = {v: {t: {k: s[k] for k in ("replans_mean", "replans_sem", "success_rate", "n_trials")}
                 for t, s in ts.items()} for v, ts in summaries.items()}
    summary = {"results": brief, "calibration_check": check, "stage_seconds": round(time.perf_counter() - t0, 1)}
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    log.info("wrote %s", out / "summary.json")
    return summary


def calibration_check(raw: Path, calibration: Path | None = None) -> dict[str, str]:
    """Was the action calibration (``calibration``, else the committed one) fitted on this collection's
    videos? Per task "ok" or what differs (logged as a warning: the decoder then reads plans with
    constants fitted on other data)."""
    problems = check_fitted_data(read_index(raw / "index.parquet"), calibration)
    for task, problem in problems.items():
        if problem:
            log.warning("the action calibration of %s was not fitted on %s: %s; refit it with "
                        "`python benchmarks/action.py --fit` (then commit ise/action/calibration.json)", task, raw, problem)
    return {t: problem or "ok" for t, problem in problems.items()}


def rejection_weights_problem(p) -> str | None:
    """Why a `dinov2` rejection distance cannot run here (None: its weights, `evaluate.reject_weights`,
    load, or ``p`` uses another distance)."""
    if p.reject_kernel != "dinov2":
        return None
    try:
        make_encoder("dinov2", weights=p.reject_weights)
    except WeightsNotFoundError as e:
        return f"{e}\nFor this rejection distance set `evaluate.reject_weights` (not encode.weights, the retrieval encoder's)."
    return None
