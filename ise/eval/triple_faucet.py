"""Retrieval on three faucets in sequence over dataset sizes (issue 23; the paper's appendix table).

The paper measures whether the state embedding identifies a combinatorial hidden parameter: three
faucets, each turning one way only (2³ = 8 modes, :mod:`ise.envs.faucets`), and the exact-match rate of
the retrieved object's modes against the scene's, over datasets of (successes, failures) = (2, 14),
(10, 70), (40, 280), (120, 840). Here:

1. **Collection** (``stages/triple_faucet_collect.py``): ``layouts`` layouts × the 8 modes = the objects, each tried with every
   guess (the 7 wrong ones, then the correct one), so n objects give (n, 7n) videos. The dataset sizes
   are nested prefixes of the objects in :func:`object_order` (layout by layout, the modes of a layout
   in a seeded order), so the paper's four sizes are 2, 10, 40 and 120 objects of 15 layouts.
2. **Embeddings** per size: the encode stage's encoder over the videos (``encode.n_frames`` frames), PCA
   fitted on that size's videos alone (``encode.pca_dim`` components, capped by the video count), as
   the encode stage does for a suite task (:func:`ise.data.embeddings.build_task_embeddings`).
3. **Queries** (:func:`run_query`): ``n_queries`` fresh scenes (seeds ``seed_start`` + i, disjoint from
   every other seed range), θ = mode i mod 8 (balanced), a wrong guess drawn from the seed among the
   other 7, executed with the scripted policy: the failure video the method reads
   (:data:`ise.planning.step.READ_FRAMES`). Each size's :class:`ise.planning.retrieval.Retriever` gives
   p_i ∝ exp(−d_i/τ) over that size's videos (``evaluate.tau``); the **exact-match rate** is
   Σ p_i·[θ_i = θ] (expected under p; ``nearest``: the argmax entry's), **random** the same under the
   uniform p.

What a failure can tell. The policy stops at the first jam (faucet k, the first letter where the guess
and θ differ), so the video shows θ's letters before k and that letter k is not the guess's; the later
letters are not shown. The best any retrieval can do is uniform over the dataset objects whose mode
agrees with all of that (:func:`ceiling`); averaged over a uniform wrong guess and a dataset holding every
mode equally, that is 4/7·1/4 + 2/7·1/2 + 1/7·1 = 3/7 ≈ 0.43. The paper's policy may show more of θ per
failure (its rates reach 0.68): the ceiling row says how far from its own limit each size is.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ise.data.embeddings import load_embeddings
from ise.encoders import make_encoder
from ise.envs import make_env
from ise.envs.faucets import N_FAUCETS
from ise.envs.runner import rollout
from ise.envs.spec import FAUCETS_MODES
from ise.eval.metrics import paired_difference
from ise.planning.retrieval import Retriever
from ise.planning.step import EXECUTION_FRAMES, READ_FRAMES
from ise.stats import mean_sem

log = logging.getLogger(__name__)

TASK = "turn_faucets"
ROWS = ("exact_match", "nearest", "random", "ceiling")
"""Per query and size: the expected exact match under p, the argmax entry's, the uniform p's, the best possible."""

_WORKER: dict = {}


def object_order(n_objects: int, seed: int = 0) -> list[int]:
    """The order in which objects join the nested dataset sizes: layout by layout (the collection numbers
    object ``layout · 8 + j`` for mode j), the 8 modes of each layout in a seeded random order, so that a
    2-object dataset is one layout with two random modes and every 8-object step adds each mode once."""
    n_modes = len(FAUCETS_MODES)
    if n_objects % n_modes:
        raise ValueError(f"{n_objects} objects is not a whole number of layouts × {n_modes} modes")
    rng = np.random.default_rng([seed, 0x3FA0])
    return [layout * n_modes + int(j) for layout in range(n_objects // n_modes) for j in rng.permutation(n_modes)]


def size_label(n_objects: int) -> str:
    """The paper's label of a dataset size: (successes, failures)."""
    return f"({n_objects}, {(len(FAUCETS_MODES) - 1) * n_objects})"


def first_jam(guess: str, theta: str) -> int:
    """The faucet at which ``guess`` jams under ``theta`` (the first differing letter); 3 = no jam (success)."""
    return next((k for k in range(N_FAUCETS) if guess[k] != theta[k]), N_FAUCETS)


def ceiling(theta: str, guess: str, modes) -> float:
    """The best expected exact match any retrieval of this failure can reach over a dataset whose objects
    have ``modes``: uniform over the objects consistent with what the video shows (the letters before the
    jam equal the guess's, the jammed letter differs). 0 when the dataset holds no consistent object."""
    k = first_jam(guess, theta)
    modes = [str(m) for m in modes]
    consistent = [m for m in modes if first_jam(guess, m) == k]
    return consistent.count(theta) / len(consistent) if consistent else 0.0


def query_scene(seed_start: int, i: int) -> tuple[int, str, str]:
    """(seed, θ, wrong guess) of query ``i``: θ = mode i mod 8, the guess drawn from the seed among the other 7."""
    seed = seed_start + i
    theta = FAUCETS_MODES[i % len(FAUCETS_MODES)]
    others = [m for m in FAUCETS_MODES if m != theta]
    guess = others[int(np.random.default_rng([seed, 0xFA5]).integers(len(others)))]
    return seed, theta, guess


def _init_worker(embeddings: dict[str, str], encoder: str, weights: str | None, tau: float, image_size: int) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import cv2

    cv2.setNumThreads(1)
    enc = make_encoder(encoder, weights=weights)
    retrievers = {}
    for label, path in embeddings.items():
        emb = load_embeddings(Path(path))
        retrievers[label] = Retriever(emb, enc, np.zeros((len(emb["object_ids"]), 1), np.float32))  # states: unused
    _WORKER.update(retrievers=retrievers, tau=tau, env=make_env(TASK, image_size=image_size))


def run_query(job: tuple[int, int]) -> dict:
    """Query ``i`` (job: i, seed_start): its failure executed, then retrieved against every dataset size."""
    i, seed_start = job
    seed, theta, guess = query_scene(seed_start, i)
    env = _WORKER["env"]
    env.reset(seed=seed, options={"hidden": theta})
    ro = rollout(env, guess, n_frames=EXECUTION_FRAMES, keep=READ_FRAMES)
    rec = {"i": i, "seed": seed, "hidden": theta, "guess": guess, "jam": first_jam(guess, theta),
           "success": bool(ro.success), "length": int(ro.length)}
    if ro.success:  # a wrong guess cannot turn every faucet its way (calibration: 0 of 100)
        raise RuntimeError(f"turn_faucets seed {seed}: the wrong guess {guess} succeeded under {theta}")
    for label, r in _WORKER["retrievers"].items():
        p = r.probs(ro.frames[None], _WORKER["tau"])
        match = (r.entry_hidden.astype(str) == theta).astype(float)
        rec[label] = {"exact_match": float(p @ match), "nearest": float(match[int(np.argmax(p))]),
                      "random": float(match.mean()), "ceiling": ceiling(theta, guess, r.object_hidden)}
    return rec


def measure(n_queries: int, seed_start: int, embeddings: dict[str, str], encoder: str, weights: str | None,
            tau: float, image_size: int, workers: int, done: dict[int, dict] | None = None, on_record=None) -> list[dict]:
    """Every query's record (:func:`run_query`), those in ``done`` (keyed by i) reused, each new one passed
    to ``on_record`` as it arrives (an interrupted run keeps what it finished)."""
    done = dict(done or {})
    jobs = [(i, seed_start) for i in range(n_queries) if i not in done]
    init = (embeddings, encoder, weights, tau, image_size)
    with tqdm(total=n_queries, initial=n_queries - len(jobs), desc="triple faucet queries", unit="query") as bar:
        if workers <= 1 or len(jobs) <= 1:
            if jobs:
                _init_worker(*init)
            results, pool = map(run_query, jobs), None
        else:
            pool = mp.get_context("spawn").Pool(workers, initializer=_init_worker, initargs=init)
            results = pool.imap_unordered(run_query, jobs, chunksize=4)
        try:
            for rec in results:
                done[rec["i"]] = rec
                if on_record is not None:
                    on_record(rec)
                bar.update(1)
        finally:
            if pool is not None:
                pool.terminate()
    return [done[i] for i in range(n_queries)]


def summarise(records: list[dict], labels: list[str]) -> dict:
    """Per size label: {row: {"mean", "sem", "n"}} (:data:`ROWS`), ``minus_random`` (exact match − random,
    paired over the queries), ``minus_previous`` (− the previous size's, paired: the queries are shared),
    ``by_jam`` {k: exact match and ceiling of the queries jammed at faucet k}."""
    out = {}
    for j, label in enumerate(labels):
        s: dict = {}
        for row in ROWS:
            m, se = mean_sem([r[label][row] for r in records])
            s[row] = {"mean": m, "sem": se, "n": len(records)}
        exact = [r[label]["exact_match"] for r in records]
        s["minus_random"] = paired_difference(exact, [r[label]["random"] for r in records])
        if j:
            s["minus_previous"] = paired_difference(exact, [r[labels[j - 1]]["exact_match"] for r in records])
        s["by_jam"] = {}
        for k in range(N_FAUCETS):
            recs = [r for r in records if r["jam"] == k]
            if recs:
                m, se = mean_sem([r[label]["exact_match"] for r in recs])
                s["by_jam"][str(k)] = {"exact_match": m, "sem": se, "n": len(recs),
                                       "ceiling": float(np.mean([r[label]["ceiling"] for r in recs]))}
        out[label] = s
    return out
