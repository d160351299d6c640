"""A subset of a collection for the data-scale ablation (params `data_scale`; the paper's 28 % table).

The paper's 28 % data keeps every successful video and cuts the failures per task: 6000 → 1000 on the
bars, 1560 → 1300 on slide brick, box and faucet unchanged (its presets `paper` → `paper28`). Our
default collection has fewer failures per object (3 on the continuous tasks), so the subset keeps the
same *fraction* of each task's failures: :func:`failure_fractions` reads it off the two presets.
Which failures stay is spread as evenly over the objects as the count allows (each object's failures in
a random order; the first of every object before any second), so that the cut thins every object's
history instead of removing some objects' entirely.

The subset is an episode index (``index.parquet``) of its own whose ``shard`` column points at the full
collection's shards (a path relative to the subset's directory), so no video is copied: every reader
(:func:`ise.data.index.load_frames`) resolves ``root / shard`` as for the full collection.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ise.data.collect import PRESETS


def failure_fractions(full: str, cut: str, tasks: Sequence[str]) -> dict[str, float]:
    """Per task: the failures of preset ``cut`` as a fraction of preset ``full``'s (objects × failures each)."""
    out = {}
    for task in tasks:
        a, b = PRESETS[full][task], PRESETS[cut][task]
        n_full, n_cut = a.n_objects(task) * a.failures, b.n_objects(task) * b.failures
        if n_full == 0:
            raise ValueError(f"preset {full!r} collects no failures of {task}: it cannot be the 100 % of a cut")
        out[task] = n_cut / n_full
    return out


def choose_failures(object_ids: np.ndarray, n_keep: int, rng: np.random.Generator) -> np.ndarray:
    """Positions (into ``object_ids``, one entry per failure) of the ``n_keep`` failures kept: every
    object's failures ranked in a random order, rank 0 of all objects (in a random object order) first,
    then rank 1, and so on."""
    n = len(object_ids)
    if not 0 <= n_keep <= n:
        raise ValueError(f"cannot keep {n_keep} of {n} failures")
    within = np.empty(n, dtype=np.int64)
    order = rng.permutation(n)
    seen: dict[int, int] = {}
    for i in order:
        o = int(object_ids[i])
        within[i] = seen.get(o, 0)
        seen[o] = within[i] + 1
    objects = np.unique(object_ids)
    object_rank = dict(zip(objects.tolist(), rng.permutation(len(objects)).tolist()))
    key = np.array([object_rank[int(o)] for o in object_ids])
    return np.lexsort((key, within))[:n_keep]


def subset_table(table, fractions: Mapping[str, float], seed: int, src: Path, dst: Path):
    """The subset of the index ``table`` (a pyarrow Table of ``src/index.parquet``) to be written to
    ``dst/index.parquet``: every success, ``round(fraction · failures)`` failures per task, and the
    ``shard`` column rewritten relative to ``dst``. Tasks of the table without a fraction raise."""
    import pyarrow as pa

    df = table.select(["task", "object_id", "success"]).to_pandas()
    missing = sorted(set(df["task"]) - set(fractions))
    if missing:
        raise ValueError(f"no failure fraction for tasks {missing} (fractions cover {sorted(fractions)})")
    keep = df["success"].to_numpy().copy()
    rng = np.random.default_rng(seed)
    for task in sorted(fractions):
        rows = np.flatnonzero((df["task"] == task).to_numpy() & ~df["success"].to_numpy())
        n_keep = int(round(fractions[task] * len(rows)))
        keep[rows[choose_failures(df["object_id"].to_numpy()[rows], n_keep, rng)]] = True
    out = table.filter(pa.array(keep))
    shards = [os.path.relpath(Path(src) / s, Path(dst)) for s in out.column("shard").to_pylist()]
    return out.set_column(out.schema.get_field_index("shard"), "shard", pa.array(shards, pa.string()))


def counts(df) -> dict[str, dict[str, int]]:
    """Per task of an index DataFrame: episodes, successes, failures and objects."""
    return {task: {"episodes": int(len(g)), "successes": int(g["success"].sum()),
                   "failures": int((~g["success"]).sum()), "objects": int(g["object_id"].nunique())}
            for task, g in df.groupby("task")}
