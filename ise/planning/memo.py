"""A memo of the two costly computations of an attempt, shared by every run that makes the same one.

An attempt's plans are a function of the planner (model, upsampler, sampler settings), the scene's
first frame, the task, the n state vectors that condition them (None: the null embedding) and the
noise seed (the trial's seed and the attempt); its execution is a function of the plan executed, the
scene (seed, θ), the Action Module's settings and which frames are rendered. Ablation sweep points
repeat many of them: attempt 0 is the same for every variant and point, and points that differ only
in how a candidate is selected (the rejection distance, Attract) make the same plans for as long as
their selections agree. :class:`Memo` keeps each result on disk under a key of exactly those inputs,
so the second run that needs it reads it instead of computing it again: the trials are the same,
attempt for attempt (tested), and cost less.

The key's namespace (:func:`ise.eval.cache.memo_namespace`) covers what the key does not: the model
and upsampler weights, the sampler and action params, the action calibration, the CPU's instruction
set and the code of the trial (an edit anywhere on it starts a new namespace). A hit returns the
stored result with the seconds its computation took, and the attempt's record lists what came from
the memo (``memo``). Files are written atomically (a temporary file, then a rename), so concurrent
workers and stages share a memo safely; an unreadable entry is recomputed (and rewritten).
"""

from __future__ import annotations

import hashlib
import logging
import pickle
import zlib
from pathlib import Path

import numpy as np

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
        tmp = path.with_name(f".{path.name}.{id(value)}.tmp")
        tmp.write_bytes(zlib.compress(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL), 1))
        tmp.replace(path)

    def plan(self, planner, first: np.ndarray, task: int, states: np.ndarray | None, n: int, seed: int,
             info: dict) -> dict:
        """``planner.plan(first, task, states, n, seed)`` with its sampling (the costly part) from the memo
        where it was made before; the upsampling, cheap and deterministic, is redone (so the memo holds
        the 32² plans only)."""
        key = _digest("plan", first, task, None if states is None else np.ascontiguousarray(states, np.float32), n, seed)
        got = self._get("plan", key)
        if got is not None:
            self.hits["plan"] += 1
            info.setdefault("memo", []).append("plan")
        else:
            self.misses["plan"] += 1
            got = planner.sample(first, task, states, n, seed)
            self._put("plan", key, got)
        low, seconds = got
        return planner.upsample(low, first, seconds)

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
