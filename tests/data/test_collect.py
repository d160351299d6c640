"""Collection: the plan, determinism across worker counts, atomic shards, resume and corrupt-shard errors."""

from __future__ import annotations

import numpy as np
import pytest

from ise.data.collect import PRESETS, collect, plan_task, split_objects
from ise.data.index import load_frames, read_index, write_index
from ise.data.shards import ShardError
from ise.envs import oracle_guess

KW = dict(n_frames=4, image_size=32, objects_per_shard=1, val_fraction=0.34, test_fraction=0.34)


def test_plan_failures_then_correct_with_distinct_wrong_guesses():
    objects = plan_task("push_bar", n_objects=5, n_failures=24)
    for eps in objects:
        assert [e.attempt for e in eps] == list(range(25))
        assert all(e.object_id == eps[0].object_id and e.seed == eps[0].seed for e in eps)
        assert eps[-1].correct and eps[-1].guess == oracle_guess("push_bar", eps[-1].hidden)
        wrong = [e.guess for e in eps[:-1]]
        assert len(set(wrong)) == 24 and eps[-1].guess not in wrong
    assert len({e[0].seed for e in objects}) == 5
    with pytest.raises(ValueError, match="distinct wrong guesses"):
        plan_task("open_box", 2, 2)


def test_presets_match_the_paper_counts():
    paper = {t: n * f for t, (n, f) in PRESETS["paper"].items()}
    assert paper == {"push_bar": 6000, "pick_bar": 6000, "slide_brick": 1560, "open_box": 20, "turn_faucet": 20}
    assert {t: n * f for t, (n, f) in PRESETS["paper28"].items()}["slide_brick"] == 1300


def test_split_is_by_object_and_seeded():
    labels = split_objects("pick_bar", 20, 0.1, 0.2)
    assert labels.count("val") == 2 and labels.count("test") == 4
    assert labels == split_objects("pick_bar", 20, 0.1, 0.2)


@pytest.mark.sim
def test_collection_is_deterministic_across_worker_counts_and_resumes(tmp_path):
    counts = {"open_box": (3, 1), "pick_bar": (2, 2)}
    rows1, _ = collect(tmp_path / "a", list(counts), counts, workers=1, progress=False, **KW)
    rows2, _ = collect(tmp_path / "b", list(counts), counts, workers=2, progress=False, **KW)
    strip = lambda rows: sorted((r["key"], r["success"], r["length"], str(r["guess"]), r["split"]) for r in rows)  # noqa: E731
    assert strip(rows1) == strip(rows2)
    write_index(tmp_path / "a" / "index.parquet", rows1)
    write_index(tmp_path / "b" / "index.parquet", rows2)
    ia, ib = read_index(tmp_path / "a" / "index.parquet"), read_index(tmp_path / "b" / "index.parquet")
    assert ia.equals(ib)
    fa, fb = load_frames(ia, tmp_path / "a"), load_frames(ib, tmp_path / "b")
    assert fa.keys() == fb.keys() and all(np.array_equal(fa[k], fb[k]) for k in fa)
    assert next(iter(fa.values())).shape == (4, 32, 32, 3)
    # each object's attempts share a split
    assert (ia.groupby(["task", "object_id"])["split"].nunique() == 1).all()

    # resume: delete one shard, leave a stale temp file; a rerun collects exactly that shard
    shard = tmp_path / "a" / ia.shard.iloc[0]
    n_in_shard = int((ia.shard == ia.shard.iloc[0]).sum())
    shard.unlink()
    (shard.parent / f".{shard.name}.999.tmp").write_bytes(b"partial")
    rows3, stats = collect(tmp_path / "a", list(counts), counts, workers=1, progress=False, **KW)
    assert stats["episodes_collected"] == n_in_shard and strip(rows3) == strip(rows1)
    assert not list(shard.parent.glob(".*.tmp"))


@pytest.mark.sim
def test_truncated_or_missing_shard_is_a_clear_error(tmp_path):
    counts = {"turn_faucet": (2, 1)}
    rows, _ = collect(tmp_path, ["turn_faucet"], counts, workers=1, progress=False, **KW)
    write_index(tmp_path / "index.parquet", rows)
    index = read_index(tmp_path / "index.parquet")
    shard = tmp_path / index.shard.iloc[0]
    data = shard.read_bytes()
    shard.write_bytes(data[: len(data) // 2])
    with pytest.raises(ShardError, match=rf"{shard.name}.*(corrupt|lacks|incomplete).*dvc repro collect"):
        load_frames(index, tmp_path)
    shard.unlink()
    with pytest.raises(ShardError, match=rf"{shard.name} is missing.*dvc repro collect"):
        load_frames(index, tmp_path)
    # the interrupted state is repaired by a rerun
    rows2, stats = collect(tmp_path, ["turn_faucet"], counts, workers=1, progress=False, **KW)
    assert stats["episodes_collected"] == 2
    assert len(load_frames(index, tmp_path)) == 4


def test_row_value_gives_floats_for_continuous_and_mode_names_for_discrete_tasks():
    import pandas as pd

    from ise.data.index import row_value

    bar = pd.Series({"hidden": "0.105", "hidden_value": 0.105, "guess": "-0.0", "guess_value": -0.0})
    box = pd.Series({"hidden": "slide", "hidden_value": float("nan"), "guess": "lift", "guess_value": float("nan")})
    assert row_value(bar, "hidden") == 0.105 and isinstance(row_value(bar, "guess"), float)
    assert row_value(box, "hidden") == "slide" and row_value(box, "guess") == "lift"
