"""The data-scale subset (ise.data.subset): every success kept, failures cut per task in the paper's
ratio, spread evenly over the objects, the shards of the full collection still found."""

from __future__ import annotations

import numpy as np
import pytest

from ise.data.index import rows_to_table
from ise.data.subset import choose_failures, failure_fractions, subset_table


def test_the_fractions_are_the_papers_28_percent_table():
    # 6000 -> 1000 on the bars, 1560 -> 1300 on slide brick, box and faucet unchanged
    f = failure_fractions("paper", "paper28", ["push_bar", "pick_bar", "slide_brick", "open_box", "turn_faucet"])
    assert f["push_bar"] == pytest.approx(1000 / 6000) and f["pick_bar"] == pytest.approx(1000 / 6000)
    assert f["slide_brick"] == pytest.approx(1300 / 1560)
    assert f["open_box"] == 1.0 and f["turn_faucet"] == 1.0


@pytest.mark.parametrize("n_keep", [0, 5, 10, 17, 30])
def test_kept_failures_are_spread_evenly_over_the_objects(n_keep):
    objects = np.repeat(np.arange(10), 3)  # 10 objects with 3 failures each
    picked = choose_failures(objects, n_keep, np.random.default_rng(0))
    assert len(picked) == len(set(picked.tolist())) == n_keep
    per_object = np.bincount(objects[picked], minlength=10)
    assert per_object.max() - per_object.min() <= 1  # no object keeps two before every object has one


def test_choose_failures_rejects_more_than_there_are():
    with pytest.raises(ValueError, match="cannot keep 4 of 3"):
        choose_failures(np.zeros(3, dtype=int), 4, np.random.default_rng(0))


def _table(tasks):
    rows = []
    for task in tasks:
        for obj in range(6):
            for attempt in range(4):  # 3 failures, then the success
                rows.append({"task": task, "object_id": obj, "attempt": attempt, "hidden": 0.1, "guess": 0.1 + attempt,
                             "success": attempt == 3, "length": 10, "seed": obj, "split": "train",
                             "shard": f"{task}/{task}-0000{obj // 3}.tar", "key": f"{task}_{obj:05d}_{attempt:02d}",
                             "correct": attempt == 3, "n_frames": 8})
    return rows_to_table(rows)


def test_subset_keeps_every_success_and_the_fraction_of_failures(tmp_path):
    table = _table(["push_bar", "open_box"])
    src, dst = tmp_path / "raw", tmp_path / "scale" / "raw"
    out = subset_table(table, {"push_bar": 1 / 6, "open_box": 1.0}, 0, src, dst).to_pandas()
    for task, n_fail in (("push_bar", 3), ("open_box", 18)):
        rows = out[out["task"] == task]
        assert rows["success"].sum() == 6 and (~rows["success"]).sum() == n_fail
    # the same columns and types as the full index, the shards resolved from the subset's directory
    assert subset_table(table, {"push_bar": 1 / 6, "open_box": 1.0}, 0, src, dst).schema == table.schema
    assert all((dst / s).resolve() == (src / f"{t}/{t}-0000{o // 3}.tar").resolve()
               for s, t, o in zip(out["shard"], out["task"], out["object_id"]))
    other = subset_table(table, {"push_bar": 1 / 6, "open_box": 1.0}, 1, src, dst).to_pandas()
    assert set(other["key"]) != set(out["key"])  # the seed chooses which failures stay
    with pytest.raises(ValueError, match="no failure fraction for tasks \\['open_box'\\]"):
        subset_table(table, {"push_bar": 0.5}, 0, src, dst)
