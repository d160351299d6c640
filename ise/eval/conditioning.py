"""Does the planner use the state embedding? Plans on unseen layouts with three embeddings, executed.

The method's premise (design §2) is that a plan conditioned on the right state embedding depicts the
right guess. This measures it directly, per task, on layouts that no training video shows (fresh
scene seeds, ``seed_start`` + …, disjoint from collection, calibration and evaluation seeds), each
with a θ from the values the training objects were collected with:

- ``null``: the learned null embedding (what AVDC, and every variant's first attempt, sees);
- ``own``: the object's own canonical embedding — its correct-guess video rolled out in this scene,
  encoded and projected exactly as ``encode`` does for the dataset (skipped when the physics fails
  even the correct guess);
- ``cross``: the canonical embedding of a *training* object with the same θ on another layout, the
  best that retrieval can ever return for a new scene: with ``cross="nearest"`` the one on the
  training layout whose first frame is nearest to this scene's (what retrieval with
  ``evaluate.match_layout`` returns when it finds the right θ), with ``"any"`` one drawn at random.

For each, one plan from the real first frame with the same DDIM noise, decoded by the Action Module
and executed by the scripted controller: the decoded guess's error against the correct guess
(|Δ| in the guess's unit for the continuous tasks, the share of wrong modes for the discrete ones)
and the executed success rate, with standard errors over objects, and the paired differences to
``null``. A model that ignores the embedding gives the same numbers for all three.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ise.constants import CONDITIONS, task_index
from ise.data.datamodule import model_states
from ise.data.embeddings import load_embeddings
from ise.data.index import read_index
from ise.encoders import make_encoder, subsample_indices
from ise.envs import make_env, oracle_guess
from ise.envs.spec import get_spec
from ise.planning.planner import load_planner
from ise.planning.retrieval import Retriever, layout_mask_signatures
from ise.planning.step import READ_FRAMES, act, execute, observe

log = logging.getLogger(__name__)

_WORKER: dict = {}


def _init_worker(paths: dict, action_params, upsample: bool, guidance_scale: float | None = None,
                 cross: str = "nearest", sampler: dict | None = None, layout_distance: str = "frame") -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import cv2
    import torch

    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    cv2.setNumThreads(1)
    _WORKER.update(paths=paths, action=action_params, upsample=upsample, guidance=guidance_scale, cross=cross,
                   sampler=sampler, layout_distance=layout_distance, ctx={})


def _context(task: str) -> dict:
    """Per worker and task: env, planner, retriever (encoder + PCA) and the training objects by θ."""
    w = _WORKER
    if task not in w["ctx"]:
        sampler = dict(w["sampler"] or {})
        if w["guidance"] is not None:  # conditioning.guidance_scale overrides evaluate's
            sampler["guidance_scale"] = w["guidance"]
        planner = next(iter(w["ctx"].values()))["planner"] if w["ctx"] else load_planner(
            Path(w["paths"]["models"]), w["upsample"], sampler)
        encoder_name = (planner.module.hparams.get("data") or {}).get("encoder", "pixels")
        emb = load_embeddings(Path(w["paths"]["embeddings"]) / encoder_name / f"{task}.npz")
        states = model_states(emb, planner.state_kind)
        encoder = make_encoder(encoder_name, weights=w["paths"].get("weights"))
        env, retriever = make_env(task), Retriever(emb, encoder, states)
        if w["cross"] == "nearest" and w["layout_distance"] == "object":
            index = read_index(Path(w["paths"]["raw"]) / "index.parquet")
            retriever.set_layout_masks(layout_mask_signatures(env, index[index["task"] == task], emb["object_ids"]))
        w["ctx"][task] = {"planner": planner, "emb": emb, "states": states, "env": env, "retriever": retriever}
    return w["ctx"][task]


def own_state(retriever, video: np.ndarray, kind: str) -> np.ndarray:
    """The model-space state of one success video (T, H, W, 3), as ``encode`` + ``model_states`` make it."""
    z = retriever.features(video[None])  # PCA projection, L2-normalised (design §A4)
    if kind == "pca":
        return (z * np.float32(np.sqrt(z.shape[1]))).astype(np.float32)
    if kind == "raw":
        return retriever.encoder.encode(video[None][:, subsample_indices(len(video), retriever.n_frames)])
    raise ValueError(f"unknown state kind {kind!r}")


def _probe(job: tuple) -> dict:
    """One object: (task, index, scene seed, θ, cross state row) → per-condition outcome."""
    task, i, seed, hidden, cross_row = job
    c = _context(task)
    env, planner = c["env"], c["planner"]
    correct = oracle_guess(task, hidden)
    scene = observe(env, seed, hidden)
    # the object's own embedding: its correct-guess video encoded as `encode` encodes collected ones, from the
    # frames that encoding subsamples (F = 8: the 8 the evaluation reads, a subsample of which is all of them)
    own = execute(env, scene, correct, frames="read" if c["retriever"].n_frames == len(READ_FRAMES) else "all")
    if _WORKER["cross"] == "nearest":
        cross_row = c["retriever"].nearest_layout([cross_row], scene.rgb, scene.mask)[0]
    states = {"null": None, "cross": c["states"][cross_row][None]}
    if own.success:
        states["own"] = own_state(c["retriever"], own.frames, planner.state_kind)
    out = {"task": task, "object": i, "seed": seed, "hidden": hidden, "correct": correct,
           "oracle_success": bool(own.success), "cross_object": int(c["emb"]["object_ids"][cross_row])}
    for name, st in states.items():
        plan = planner.plan(scene.rgb, task_index(task), st, 1, seed)["frames"][0]  # the same noise
        step = act(env, scene, plan, _WORKER["action"], frames="none")
        err = float(step.guess != correct) if isinstance(correct, str) else abs(float(step.guess) - float(correct))
        out[name] = {"guess": step.guess, "success": bool(step.rollout.success), "error": err}
    return out


def plan_jobs(task: str, emb: dict, n_objects: int, seed_start: int) -> list:
    """The probed objects of ``task``: fresh layouts, θ cycling over the training objects' θ values in
    a seeded order, each paired with a same-θ training object (its state row) drawn at random."""
    spec = get_spec(task)
    train = [j for j, s in enumerate(emb["object_split"]) if s == "train"]
    by_theta: dict[str, list[int]] = {}
    for j in train:
        by_theta.setdefault(str(emb["object_hidden"][j]), []).append(j)
    if not by_theta:
        raise ValueError(f"{task}: no training object has a canonical embedding: run `dvc repro collect encode`")
    t_idx = task_index(task)
    rng = np.random.default_rng([t_idx, seed_start, 0xC0D])
    thetas = sorted(by_theta, key=lambda h: (float(h) if spec.continuous else h))
    order = np.resize(rng.permutation(len(thetas)), n_objects)
    jobs = []
    for i in range(n_objects):
        h = thetas[int(order[i])]
        row = int(rng.choice(by_theta[h]))
        hidden = float(h) if spec.continuous else h
        jobs.append((task, i, seed_start + t_idx * 10_000 + i, hidden, row))
    return jobs


def _mean_sem(x) -> tuple[float | None, float | None]:
    x = np.asarray(x, float)
    if not len(x):
        return None, None
    return float(x.mean()), (float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else None)


def summarise_task(records: list[dict], continuous: bool) -> dict:
    """Per condition: success and guess error (mean, s.e.); paired differences to null, over the
    objects where the condition exists (``own`` needs a successful correct-guess rollout)."""
    err_key = "guess_abs_error" if continuous else "guess_wrong"
    out: dict = {"n_objects": len(records), "continuous": continuous,
                 "oracle_success": float(np.mean([r["oracle_success"] for r in records]))}
    for name in CONDITIONS:
        recs = [r for r in records if name in r]
        s, se = _mean_sem([r[name]["success"] for r in recs])
        e, ee = _mean_sem([r[name]["error"] for r in recs])
        row = {"n": len(recs), "success": s, "success_sem": se, err_key: e, f"{err_key}_sem": ee}
        if name != "null" and recs:
            ds, dse = _mean_sem([r[name]["success"] - r["null"]["success"] for r in recs])
            de, dee = _mean_sem([r[name]["error"] - r["null"]["error"] for r in recs])
            null_err = float(np.mean([r["null"]["error"] for r in recs]))
            row.update({"success_minus_null": ds, "success_minus_null_sem": dse,
                        f"{err_key}_minus_null": de, f"{err_key}_minus_null_sem": dee,
                        "error_over_null": (e / null_err) if null_err > 0 else None,
                        "same_outcome_as_null": float(np.mean([r[name]["success"] == r["null"]["success"]
                                                               for r in recs]))})
        out[name] = row
    return out


def measure(tasks: list[str], paths: dict, action_params, n_objects: int, seed_start: int, workers: int = 2,
            upsample: bool = True, guidance_scale: float | None = None,
            cross: str = "nearest", progress: bool = True, sampler: dict | None = None,
            layout_distance: str = "frame") -> dict:
    """Probe ``n_objects`` fresh layouts per task (in ``workers`` processes); per-task summaries and records.

    ``sampler``: the planner's sampler keywords (``EvaluateParams.sampler``; None: the model's DDIM);
    ``layout_distance``: how ``cross="nearest"`` finds the nearest training layout (``frame`` | ``object``,
    as ``evaluate.layout_distance``; ``object`` reads ``paths["raw"]``'s index for the training scenes)."""
    planner = load_planner(Path(paths["models"]), upsample=False)
    encoder_name = (planner.module.hparams.get("data") or {}).get("encoder", "pixels")
    jobs = []
    for task in tasks:
        emb = load_embeddings(Path(paths["embeddings"]) / encoder_name / f"{task}.npz")
        jobs += plan_jobs(task, emb, n_objects, seed_start)
    records: dict[str, list] = {t: [] for t in tasks}
    bar = tqdm(total=len(jobs), desc="conditioning", unit="object", disable=not progress)
    if workers <= 1:
        _init_worker(paths, action_params, upsample, guidance_scale, cross, sampler, layout_distance)
        results = map(_probe, jobs)
        for r in results:
            records[r["task"]].append(r)
            bar.update()
    else:
        with mp.get_context("spawn").Pool(workers, initializer=_init_worker,
                                          initargs=(paths, action_params, upsample, guidance_scale, cross,
                                                    sampler, layout_distance)) as pool:
            for r in pool.imap_unordered(_probe, jobs):
                records[r["task"]].append(r)
                bar.update()
    bar.close()
    out = {}
    for task in tasks:
        recs = sorted(records[task], key=lambda r: r["object"])
        out[task] = {"summary": summarise_task(recs, get_spec(task).continuous), "records": recs}
    return out
