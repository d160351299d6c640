"""The conditioning measurement's bookkeeping: which objects are probed, and how outcomes are summarised."""

from __future__ import annotations

import numpy as np
import pytest

from ise.eval.conditioning import plan_jobs, summarise_task


def _emb(hidden, split):
    return {"object_ids": np.arange(len(hidden), dtype=np.int32), "object_hidden": np.array(hidden),
            "object_split": np.array(split)}


def test_jobs_use_fresh_layouts_and_a_same_theta_training_object():
    hidden = ["-0.18", "0.0", "0.18", "-0.18", "0.0", "0.18", "0.0"]
    split = ["train", "train", "train", "train", "train", "train", "val"]
    emb = _emb(hidden, split)
    jobs = plan_jobs("push_bar", emb, 9, 300_000)
    assert len(jobs) == 9
    seeds = [j[2] for j in jobs]
    assert len(set(seeds)) == 9 and min(seeds) >= 300_000  # one fresh layout per object
    for task, i, seed, theta, row in jobs:
        assert task == "push_bar" and isinstance(theta, float)
        assert emb["object_split"][row] == "train"  # retrieval only ever returns training objects
        assert float(emb["object_hidden"][row]) == theta
    # θ cycles over the training values, so each appears equally often
    assert sorted(np.unique([j[3] for j in jobs], return_counts=True)[1]) == [3, 3, 3]
    assert plan_jobs("push_bar", emb, 9, 300_000) == jobs  # seeded
    modes = plan_jobs("open_box", _emb(["lift", "slide"], ["train", "train"]), 4, 300_000)
    assert {j[3] for j in modes} == {"lift", "slide"} and all(isinstance(j[3], str) for j in modes)
    with pytest.raises(ValueError, match="no training object"):
        plan_jobs("push_bar", _emb(["0.0"], ["val"]), 2, 300_000)


def _rec(null, own, cross, oracle=True):
    r = {"oracle_success": oracle, "null": {"success": null[0], "error": null[1]},
         "cross": {"success": cross[0], "error": cross[1]}}
    if own is not None:
        r["own"] = {"success": own[0], "error": own[1]}
    return r


def test_summary_means_standard_errors_and_paired_differences():
    recs = [_rec((False, 0.10), (True, 0.00), (True, 0.02)),
            _rec((True, 0.01), (True, 0.01), (False, 0.06)),
            _rec((False, 0.12), None, (True, 0.00), oracle=False),
            _rec((False, 0.08), (False, 0.05), (True, 0.01))]
    s = summarise_task(recs, continuous=True)
    assert s["n_objects"] == 4 and s["oracle_success"] == 0.75
    assert s["null"]["n"] == 4 and s["null"]["success"] == 0.25
    assert s["null"]["guess_abs_error"] == pytest.approx(np.mean([0.10, 0.01, 0.12, 0.08]))
    assert s["null"]["success_sem"] == pytest.approx(np.std([0, 1, 0, 0], ddof=1) / 2)
    # own exists only where the correct guess succeeded in the scene: 3 objects, paired with their null
    assert s["own"]["n"] == 3 and s["own"]["success"] == pytest.approx(2 / 3)
    assert s["own"]["success_minus_null"] == pytest.approx(np.mean([1, 0, 0]))
    d = np.array([0.00 - 0.10, 0.01 - 0.01, 0.05 - 0.08])
    assert s["own"]["guess_abs_error_minus_null"] == pytest.approx(d.mean())
    assert s["own"]["guess_abs_error_minus_null_sem"] == pytest.approx(d.std(ddof=1) / np.sqrt(3))
    assert s["own"]["error_over_null"] == pytest.approx(np.mean([0.0, 0.01, 0.05]) / np.mean([0.10, 0.01, 0.08]))
    assert s["cross"]["same_outcome_as_null"] == pytest.approx(0.0)
    assert s["cross"]["success"] == 0.75
    discrete = summarise_task([_rec((True, 0.0), (True, 0.0), (False, 1.0))] * 2, continuous=False)
    assert discrete["cross"]["guess_wrong"] == 1.0 and discrete["null"]["guess_wrong"] == 0.0
    assert discrete["cross"]["error_over_null"] is None  # null was never wrong: no ratio


def test_the_conditioning_table_shows_each_condition_beside_null():
    from ise.eval.tables import conditioning_markdown, conditioning_table

    recs = [_rec((False, 0.10), (True, 0.00), (True, 0.02)), _rec((False, 0.08), (False, 0.04), (True, 0.01))]
    s = {"push_bar": {**summarise_task(recs, continuous=True), "val": {"gap_own": 0.021, "gap_cross": None}}}
    rows = [line.split(" | ") for line in conditioning_table(s).splitlines()[2:]]
    assert [r[2] for r in rows] == ["null", "own", "cross"] and rows[0][:2] == ["| push_bar", "2"]
    assert rows[0][3] == "0.00 ± 0.00" and rows[1][3] == "0.50 ± 0.50" and rows[2][3] == "1.00 ± 0.00"
    assert rows[1][5] == f"{0.02 / 0.09:.2f}" and rows[1][6] == "+0.50 ± 0.50"  # error / null, success − null
    assert rows[1][7] == "+2.1 % |" and rows[2][7] == "– |"  # val/loss gap; missing shows –
    doc = conditioning_markdown({"params": {"n_objects": 2, "seed_start": 300_000, "cross": "nearest"}, "tasks": s})
    assert "on 2 unseen layouts per task (scene seeds from 300000)" in doc and doc.endswith(conditioning_table(s))
    doc = conditioning_markdown({"params": {"n_objects": 2, "seed_start": 300_000, "cross": "nearest"}, "tasks": s,
                                 "sampler": {"solver": "dpmpp", "steps": 6, "spacing": "trailing"}})
    assert "(sampler: dpmpp, 6 trailing steps, as `evaluate` plans)" in doc
    assert "(nearest layout)" in doc  # a summary written before layout_distance was recorded
    doc = conditioning_markdown({"params": {"n_objects": 2, "seed_start": 300_000, "cross": "nearest"}, "tasks": s,
                                 "layout_distance": "object"})
    assert "(nearest layout by the object's first-frame mask)" in doc
