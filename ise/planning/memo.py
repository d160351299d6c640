"""A memo of the two costly computations of an attempt, shared by every run that makes the same one.

An attempt's candidate plan i is a function of the planner (model, sampler settings), the scene's first
frame, the task, the state vector that conditions it (None: the null embedding), the noise seed (the
trial's seed and the attempt) and i, since each candidate is sampled alone
(:meth:`ise.planning.planner.Planner.sample`); its execution is a function of the plan executed, the
scene (seed, θ), the Action Module's settings and which frames are rendered. Ablation sweep points
repeat many of them: attempt 0 is the same for every variant and point; points that differ only in how
a candidate is selected (the rejection distance, Attract) make the same plans for as long as their
selections agree; n = 3 makes n = 2's two candidates and one more for as long as the third is not the
one executed (retrieval draws its n states as a prefix of one stream); and the variants with one
candidate share it with those with more. :class:`Memo` keeps each result on disk under a key of
exactly those inputs, so the second run that needs it reads it instead of computing it again: the
trials are the same, attempt for attempt (tested), and cost less.

The key's namespace (:func:`ise.eval.cache.memo_namespace`) covers what the key does not: the model
and upsampler weights, the sampler and action params, the action calibration, the CPU's instruction
set and the code of the trial (an edit anywhere on it starts a new namespace). A hit returns the
stored result with the seconds its computation took, and the attempt's record lists what came from
the memo (``memo``, ``memo_plans``). Files are written atomically (a temporary file, then a rename), so
concurrent workers and stages share a memo safely; an unreadable entry is recomputed (and rewritten).
"""

from __future__ import annotations

import hashlib
import logging
import os
import pickle
import zlib
from pathlib import Path

import numpy as np
import torch

log = logging.getLogger(__name__)


def _digest(*parts) -> str:
    h = hashlib.sha1()
    for part in parts:
        data = part.tobytes() if isinstance(part, np.ndarray) else repr(part).encode()
        h.update(hashlib.sha1(data).digest())
    return h.hexdigest()


class Memo:
    """Plans and executions on disk under ``root/<namespace>/{plan,act}/<key>.pkl``."""

    def __init__(self, root: Path, namespace: str):
        self.dir = Path(root) / namespace
        self.hits = {"plan": 0, "act": 0}
        self.misses = {"plan": 0, "act": 0}

    def _path(self, kind: str, key: str) -> Path:
        return self.dir / kind / key[:2] / f"{key}.pkl"

    def _get(self, kind: str, key: str):
        path = self._path(kind, key)
        if not path.exists():
            return None
        try:
            return pickle.loads(zlib.decompress(path.read_bytes()))
        except Exception as e:  # noqa: BLE001 - a truncated or stale entry is recomputed, never trusted
            log.warning("memo entry %s is unreadable (%s): recomputing it", path, e)
            return None

    def _put(self, kind: str, key: str, value) -> None:
        path = self._path(kind, key)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{id(value)}.tmp")  # unique across processes
        tmp.write_bytes(zlib.compress(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL), 1))
        tmp.replace(path)

    def sample(self, planner, first: np.ndarray, task: int, states: np.ndarray | None, n: int, seed: int,
               info: dict) -> tuple[torch.Tensor, float]:
        """``planner.sample``'s n candidates, stacked (n, 8, 3, r, r), and their sampler seconds, each
        candidate from the memo where any run made it before: candidate i is keyed by the frame, the
        task, its own state vector (None: the null embedding), the seed and i, since it is computed alone
        (:meth:`ise.planning.planner.Planner.sample`). So a run with n = 3 finds the two candidates of a
        run with n = 2 that had the same history, and computes only the third. ``info["memo_plans"]``
        counts the candidates found; "plan" joins ``info["memo"]`` when all n were."""
        keys = [_digest("plan", first, task, None if states is None else np.ascontiguousarray(states[i], np.float32),
                        seed, i) for i in range(n)]
        got = {i: self._get("plan", key) for i, key in enumerate(keys)}
        missing = [i for i, x in got.items() if x is None]
        hits = n - len(missing)
        self.hits["plan"] += hits
        self.misses["plan"] += len(missing)
        for i, made in zip(missing, planner.sample(first, task, states, n, seed, which=missing)):
            got[i] = made
            self._put("plan", keys[i], made)
        if hits:
            info["memo_plans"] = hits
            if not missing:
                info.setdefault("memo", []).append("plan")
        return planner.stack([got[i] for i in range(n)])

    def act(self, fn, scene, plan: np.ndarray, frames: str, info: dict):
        """``fn()`` (the execution of ``plan`` in ``scene`` rendering ``frames``), from the memo where it
        was made before."""
        key = _digest("act", scene.task, scene.seed, scene.hidden, scene.rgb, frames, np.ascontiguousarray(plan))
        step = self._get("act", key)
        if step is not None:
            self.hits["act"] += 1
            info.setdefault("memo", []).append("act")
            return step
        self.misses["act"] += 1
        step = fn()
        self._put("act", key, step)
        return step
