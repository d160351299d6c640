"""Does retrieval still identify θ when the object looks like no training object? (issue 23)

The paper's appendix table (raw retrieval error of the hidden parameter, per task): **Random** (a
training object drawn uniformly), **ISE-Seen** (the query scene's object in the appearance every
training object has) and **ISE-Unseen** (the same object, colours and textures changed, geometry and
physics not). Here, per task and scene (fresh seeds ``seed_start`` + 10 000 i + …, disjoint from every
other stage's):

1. θ is the evaluation distribution's for the seed (:func:`ise.envs.calibration.eval_hidden`, as
   ``evaluate`` draws it); a *wrong* guess is executed: the other mode on the two-mode tasks; on the
   continuous ones the oracle guess of a training-grid θ drawn from the seed, redrawn while it
   succeeds. The method's query is exactly such a failure (its latest failed interaction).
2. The failure is executed twice, in the ``default`` and in the ``randomized`` object appearance
   (``evaluate.appearance``; the same seed, θ and guess, and appearance is visual only, so the same
   motion): the 8 frames the method reads (:data:`ise.planning.step.READ_FRAMES`).
3. Each video is retrieved against the training videos as the method does
   (:meth:`ise.planning.retrieval.Retriever.probs`, p_i ∝ exp(−d_i/τ) with ``evaluate.tau``), and the
   error is the expected one under p: Σ p_i·|θ_i − θ| on the continuous tasks (θ's unit: m, or the
   friction coefficient), Σ p_i·[θ_i ≠ θ] on the two-mode ones (a mismatch rate). Random is the same
   error under the uniform p. ``nearest`` (the argmax of p) is recorded beside it.

Seen and unseen share every scene, so their difference is paired (mean ± s.e. over scenes).
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ise.constants import APPEARANCE_ROWS as ROWS
from ise.constants import TASKS
from ise.data.embeddings import load_embeddings
from ise.encoders import make_encoder
from ise.envs import make_env, oracle_guess
from ise.envs.calibration import eval_hidden
from ise.envs.runner import rollout
from ise.envs.spec import get_spec
from ise.eval.metrics import paired_difference
from ise.planning.retrieval import Retriever
from ise.planning.step import EXECUTION_FRAMES, READ_FRAMES
from ise.stats import mean_sem

log = logging.getLogger(__name__)

MAX_DRAWS = 20
"""Training-grid θ drawn at most per scene for a failing guess (continuous tasks)."""

_WORKER: dict = {}


def scene_seed(seed_start: int, task: str, i: int) -> int:
    """The seed of scene ``i`` of ``task`` (10 000 apart per task, as the conditioning stage's)."""
    return seed_start + 10_000 * TASKS.index(task) + i


def wrong_guess(env, task: str, seed: int, theta):
    """A guess that fails in the scene of ``seed`` with θ = ``theta``: the other mode (two-mode tasks),
    or the oracle guess of a training-grid θ drawn from the seed, redrawn while it succeeds. Returns
    (guess, rollout of the default appearance) or (None, None) when no draw fails."""
    spec = get_spec(task)
    if not spec.continuous:
        guesses = [m for m in spec.modes if m != theta]
    else:
        rng = np.random.default_rng([seed, 0xA99])
        guesses = [oracle_guess(task, spec.train_grid[int(k)]) for k in rng.integers(len(spec.train_grid), size=MAX_DRAWS)]
    for guess in guesses:
        env.reset(seed=seed, options={"hidden": theta})
        ro = rollout(env, guess, n_frames=EXECUTION_FRAMES, keep=READ_FRAMES, keep_on_success=[])  # a success is not read
        if not ro.success:
            return guess, ro
    return None, None


def _init_worker(embeddings: str, encoder: str, weights: str | None, tau: float) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import cv2

    cv2.setNumThreads(1)
    _WORKER.update(embeddings=embeddings, encoder=encoder, weights=weights, tau=tau, ctx={})


def _context(task: str) -> dict:
    w = _WORKER
    if task not in w["ctx"]:
        emb = load_embeddings(Path(w["embeddings"]) / w["encoder"] / f"{task}.npz")
        retriever = Retriever(emb, make_encoder(w["encoder"], weights=w["weights"]),
                              np.zeros((len(emb["object_ids"]), 1), np.float32))  # states: unused by probs
        w["ctx"][task] = {"retriever": retriever, "default": make_env(task),
                          "randomized": make_env(task, appearance="randomized")}
    return w["ctx"][task]


def errors(retriever: Retriever, video: np.ndarray, theta, continuous: bool, tau: float) -> dict:
    """The retrieval error of one failure video (uint8 (8, H, W, 3)) against θ: expected under p, nearest."""
    p = retriever.probs(video[None], tau)
    if continuous:
        score = np.abs(retriever.entry_hidden.astype(float) - float(theta))
    else:
        score = (retriever.entry_hidden.astype(str) != str(theta)).astype(float)
    return {"expected": float(p @ score), "nearest": float(score[int(np.argmax(p))]), "random": float(score.mean())}


def run_scene(job: tuple[str, int, int]) -> dict:
    """One scene of ``task``: its wrong guess, executed and retrieved in both appearances."""
    task, i, seed = job
    ctx = _context(task)
    spec = get_spec(task)
    theta = eval_hidden(task, seed)
    guess, seen = wrong_guess(ctx["default"], task, seed, theta)
    rec = {"task": task, "i": i, "seed": seed, "hidden": theta, "guess": guess}
    if guess is None:
        return {**rec, "skipped": f"no failing guess in {MAX_DRAWS} draws"}
    env = ctx["randomized"]
    env.reset(seed=seed, options={"hidden": theta})
    unseen = rollout(env, guess, n_frames=EXECUTION_FRAMES, keep=READ_FRAMES)
    if unseen.success or unseen.length != seen.length:  # appearance is visual only (tested): never expected
        raise RuntimeError(f"{task} seed {seed}: the randomized appearance changed the rollout")
    tau = _WORKER["tau"]
    e_seen = errors(ctx["retriever"], seen.frames, theta, spec.continuous, tau)
    e_unseen = errors(ctx["retriever"], unseen.frames, theta, spec.continuous, tau)
    return {**rec, "random": e_seen["random"], "seen": e_seen["expected"], "unseen": e_unseen["expected"],
            "seen_nearest": e_seen["nearest"], "unseen_nearest": e_unseen["nearest"]}


def measure(tasks, n_trials: int, seed_start: int, embeddings: str, encoder: str, weights: str | None,
            tau: float, workers: int, done: dict[tuple[str, int], dict] | None = None, on_record=None) -> list[dict]:
    """Every scene's record (:func:`run_scene`), those in ``done`` (keyed (task, i)) reused, each new one
    passed to ``on_record`` as it arrives (so that an interrupted run keeps what it finished)."""
    done = dict(done or {})
    jobs = [(t, i, scene_seed(seed_start, t, i)) for t in tasks for i in range(n_trials) if (t, i) not in done]
    init = (embeddings, encoder, weights, tau)
    with tqdm(total=len(tasks) * n_trials, initial=len(tasks) * n_trials - len(jobs), desc="appearance",
              unit="scene") as bar:
        if workers <= 1 or len(jobs) <= 1:
            _init_worker(*init)
            results = map(run_scene, jobs)
            pool = None
        else:
            pool = mp.get_context("spawn").Pool(workers, initializer=_init_worker, initargs=init)
            results = pool.imap_unordered(run_scene, jobs, chunksize=4)
        try:
            for rec in results:
                done[(rec["task"], rec["i"])] = rec
                if on_record is not None:
                    on_record(rec)
                bar.update(1)
        finally:
            if pool is not None:
                pool.terminate()
    return [done[(t, i)] for t in tasks for i in range(n_trials)]


def summarise(records: list[dict], tasks) -> dict:
    """{task: {row: {"error", "sem", "n"}, "nearest": {row: ...}, "unseen_minus_seen", "seen_minus_random",
    "unseen_minus_random" (paired differences), "skipped", "continuous"}} over the scenes with a failing guess."""
    out = {}
    for task in tasks:
        recs = [r for r in records if r["task"] == task and "skipped" not in r]
        s: dict = {"continuous": get_spec(task).continuous,
                   "skipped": sum(1 for r in records if r["task"] == task and "skipped" in r)}
        if not recs:
            raise ValueError(f"{task}: no scene with a failing guess to measure retrieval on")
        for row in ROWS:
            m, se = mean_sem([r[row] for r in recs])
            s[row] = {"error": m, "sem": se, "n": len(recs)}
        s["nearest"] = {}
        for row in ("seen", "unseen"):
            m, se = mean_sem([r[f"{row}_nearest"] for r in recs])
            s["nearest"][row] = {"error": m, "sem": se, "n": len(recs)}
        s["unseen_minus_seen"] = paired_difference([r["unseen"] for r in recs], [r["seen"] for r in recs])
        for row in ("seen", "unseen"):
            s[f"{row}_minus_random"] = paired_difference([r[row] for r in recs], [r["random"] for r in recs])
        out[task] = s
    return out

