"""The episode index ``data/raw/index.parquet`` (pyarrow): one row per episode (design §7).

Columns: ``task, object_id, attempt, hidden, guess, success, length, seed, split, shard, key`` plus
``hidden_value``/``guess_value`` (floats; NaN for the discrete tasks, whose θ and guess are mode
names in ``hidden``/``guess``), ``correct`` (the attempt used the correct guess), ``n_frames`` and
``layout`` (the scene layout within the task: objects of one layout share a seed and a first frame;
splits are by layout).
``hidden`` and ``guess`` are strings so one column holds both kinds of task (floats are written
with ``repr``, which round-trips exactly).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ise.constants import ALL_TASKS, INDEX_COLUMNS
from ise.data.shards import ShardError, decode_frames, iter_shard

EXTRA_COLUMNS = ("hidden_value", "guess_value", "correct", "n_frames", "layout")


def _text(x) -> str:
    return x if isinstance(x, str) else repr(float(x))


def _value(x) -> float:
    return float(x) if isinstance(x, (int, float)) else float("nan")


def row_value(row, col: str) -> float | str:
    """An index row's ``hidden`` or ``guess`` as the env takes it: the float of ``<col>_value``, or
    the mode name for the discrete tasks."""
    v = row[f"{col}_value"]
    return row[col] if np.isnan(v) else float(v)


def rows_to_table(rows: Iterable[dict]):
    """A pyarrow Table with the index columns, sorted by (task, object_id, attempt)."""
    import pyarrow as pa

    order = {t: i for i, t in enumerate(ALL_TASKS)}
    rows = sorted(rows, key=lambda r: (order.get(r["task"], 99), r["object_id"], r["attempt"]))
    cols = {
        "task": pa.array([r["task"] for r in rows], pa.string()),
        "object_id": pa.array([r["object_id"] for r in rows], pa.int32()),
        "attempt": pa.array([r["attempt"] for r in rows], pa.int16()),
        "hidden": pa.array([_text(r["hidden"]) for r in rows], pa.string()),
        "guess": pa.array([_text(r["guess"]) for r in rows], pa.string()),
        "success": pa.array([bool(r["success"]) for r in rows], pa.bool_()),
        "length": pa.array([r["length"] for r in rows], pa.int16()),
        "seed": pa.array([r["seed"] for r in rows], pa.int64()),
        "split": pa.array([r["split"] for r in rows], pa.string()),
        "shard": pa.array([r["shard"] for r in rows], pa.string()),
        "key": pa.array([r["key"] for r in rows], pa.string()),
        "hidden_value": pa.array([_value(r["hidden"]) for r in rows], pa.float64()),
        "guess_value": pa.array([_value(r["guess"]) for r in rows], pa.float64()),
        "correct": pa.array([bool(r["correct"]) for r in rows], pa.bool_()),
        "n_frames": pa.array([r["n_frames"] for r in rows], pa.int16()),
        # rows written without a layout (one layout per seed, as before crossing): the seed names it
        "layout": pa.array([r.get("layout", r["seed"]) for r in rows], pa.int32()),
    }
    assert tuple(cols)[: len(INDEX_COLUMNS)] == INDEX_COLUMNS
    return pa.table(cols)


def write_index(path: Path, rows: Iterable[dict]) -> None:
    import pyarrow.parquet as pq

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(rows_to_table(rows), tmp)
    tmp.replace(path)


def read_index(path: Path):
    """The index as a pandas DataFrame; a clear error if it is missing."""
    import pyarrow.parquet as pq

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"episode index {path} is missing: run `dvc repro collect`")
    df = pq.read_table(path).to_pandas()
    missing = [c for c in INDEX_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"episode index {path} lacks columns {missing}: regenerate it with `dvc repro collect`")
    return df


def load_frames(index, root: Path, regenerate: str = "dvc repro collect") -> dict[str, np.ndarray]:
    """Frames of every episode in ``index`` (a DataFrame slice), keyed by episode key.

    Each shard is read once and checked against the index: a missing or truncated shard, or one
    lacking an indexed episode, raises ShardError naming the shard and the regenerating command.
    """
    root = Path(root)
    out: dict[str, np.ndarray] = {}
    for shard, keys in index.groupby("shard")["key"]:
        wanted = set(keys)
        path = root / shard
        for key, data, _ in iter_shard(path, regenerate):
            if key in wanted:
                out[key] = decode_frames(data)
        lost = wanted - set(out)
        if lost:
            raise ShardError(
                f"shard {path} lacks {len(lost)} indexed episodes (e.g. {sorted(lost)[0]}): "
                f"regenerate it with `{regenerate}`"
            )
    return out
