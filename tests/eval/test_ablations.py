"""Sweep points: their params, the reuse of the evaluate stage's trials, and the ablation table's
numbers (normalised by the default point, paired differences against it)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ise.eval import ablations
from ise.eval.cache import setting_hash, video_setting
from ise.params import ParamsError, SweepsParams, load_section

ROOT = Path(__file__).resolve().parents[2]
TASKS = ["push_bar", "open_box"]


def test_a_point_changes_only_its_key_and_the_default_point_shares_the_evaluate_setting(tmp_path, load_script):
    stage = load_script("stages/sweep.py")
    p = load_section(ROOT / "params.yaml", "evaluate")
    action = load_section(ROOT / "params.yaml", "action")
    sweeps = load_section(ROOT / "params.yaml", "sweeps")
    (tmp_path / "video").mkdir()
    (tmp_path / "video" / "last.ckpt").write_bytes(b"a model")
    (tmp_path / "upsampler").mkdir()
    (tmp_path / "upsampler" / "last.ckpt").write_bytes(b"an upsampler")
    table1 = setting_hash(video_setting(p, action, tmp_path))
    q, value, default = stage.point_params(p, sweeps, "n_candidates", str(p.n_candidates))
    assert default and value == p.n_candidates and q.variants == ["ours"] and q.n_trials == sweeps.n_trials
    assert setting_hash(video_setting(q, action, tmp_path)) == table1  # so its trials are the evaluate stage's
    q3, value, default = stage.point_params(p, sweeps, "n_candidates", "3")
    assert not default and q3.n_candidates == 3 and q3.model_dump(exclude={"n_candidates"}) == q.model_dump(
        exclude={"n_candidates"})
    assert setting_hash(video_setting(q3, action, tmp_path)) != table1
    q_avdc, _, default = stage.point_params(p, sweeps, "retrieval_rejection", "avdc")
    assert q_avdc.variants == ["avdc"] and not default
    assert setting_hash(video_setting(q_avdc, action, tmp_path)) == table1
    with pytest.raises(ParamsError, match="not a point"):
        stage.point_params(p, sweeps, "n_candidates", "9")
    with pytest.raises(ParamsError, match="no axis 'tau'"):
        stage.point_params(p, sweeps, "tau", "0.3")


def test_reuse_copies_only_missing_trials_below_t(tmp_path, load_script):
    stage = load_script("stages/sweep.py")
    src, dst = tmp_path / "eval", tmp_path / "point"
    (src / "ours").mkdir(parents=True)
    (src / "ours" / "push_bar.jsonl").write_text("".join(json.dumps({"trial": i, "replans": i}) + "\n" for i in range(5))
                                                 + '{"trial": 5, "repl')  # a line cut by a kill
    (dst / "ours").mkdir(parents=True)
    (dst / "ours" / "push_bar.jsonl").write_text(json.dumps({"trial": 1, "replans": 1}) + "\n")
    assert stage.reuse_trials(src, dst, "ours", ["push_bar", "open_box"], 3) == 2
    got = sorted(json.loads(x)["trial"] for x in (dst / "ours" / "push_bar.jsonl").read_text().splitlines())
    assert got == [0, 1, 2]
    assert stage.reuse_trials(src, dst, "ours", ["push_bar"], 3) == 0  # nothing left to copy


def _point(value, default, replans_by_task, status="ok"):
    results = {t: {"replans_mean": float(np.mean(r)), "replans_sem": float(np.std(r, ddof=1) / np.sqrt(len(r))),
                   "n_trials": len(r), "success_rate": 1.0, "replans": list(r)} for t, r in replans_by_task.items()}
    return {"value": value, "default": default, "status": status, "key": "evaluate.n_candidates", "variant": "ours",
            "results": results if status == "ok" else {}}


def test_the_table_normalises_by_the_default_point_and_pairs_trials_with_it():
    base = {"push_bar": [4, 6, 5, 7], "open_box": [1, 0, 2, 1]}
    double = {t: [2 * x for x in r] for t, r in base.items()}
    points = {"n_candidates": [_point(1, False, double), _point(2, True, base),
                               {"value": 3, "status": "not run", "results": {}, "default": None}],
              "distance": [_point("l2", True, base), _point("dinov2", False, {}, status="weights not present")]}
    s = ablations.summarise(points, TASKS)
    n = s["n_candidates"]
    assert n["default"] == "2" and n["points"]["2"]["normalised"] == pytest.approx(1.0)
    assert n["points"]["1"]["normalised"] == pytest.approx(2.0)  # twice the replans on every task
    d = n["points"]["1"]["push_bar"]["vs_default"]
    assert d["mean"] == pytest.approx(5.5) and d["n"] == 4 and d["separated"]
    se = np.std(base["push_bar"], ddof=1) / 2 / 5.5, np.std(base["open_box"], ddof=1) / 2 / 1.0
    assert n["points"]["1"]["normalised_sem"] == pytest.approx(np.hypot(*se) / 2)
    assert n["points"]["3"]["status"] == "not run" and n["points"]["3"]["normalised"] is None
    assert s["distance"]["points"]["dinov2"]["status"] == "weights not present"
    md = ablations.markdown(s, TASKS)
    assert "| **2** (default) | 4 |" in md and "worse on 2, better on 0 of 2" in md
    assert "| dinov2 | – |" in md and "weights not present" in md
    assert "\\begin{tabular}" in ablations.latex(s, TASKS)


def test_a_sweep_key_that_is_not_a_setting_is_refused():
    with pytest.raises(ValueError, match="cannot be swept"):
        SweepsParams.model_validate({"axes": {"t": {"key": "evaluate.n_trials", "values": [10, 30]}}})
    with pytest.raises(ValueError, match="not a valid evaluate.reject_kernel"):
        SweepsParams.model_validate({"axes": {"d": {"key": "evaluate.reject_kernel", "values": ["l1"]}}})


def _eval_record(root: Path, variant: str, task: str, replans: list[int], calibration: str | None = None) -> None:
    (root / variant).mkdir(parents=True, exist_ok=True)
    r = {"variant": variant, "task": task, "replans": replans, "replans_mean": float(np.mean(replans)),
         "replans_sem": float(np.std(replans, ddof=1) / np.sqrt(len(replans))), "success_rate": 1.0,
         "n_trials": len(replans)}
    if calibration is not None:
        r["action_calibration_sha1"] = calibration
    (root / variant / f"{task}.json").write_text(json.dumps(r))


def test_data_scale_pairs_each_subset_with_its_variant_on_the_whole_data(tmp_path):
    full, scale = tmp_path / "eval", tmp_path / "data_scale"
    for task in TASKS:
        _eval_record(full, "ours", task, [1, 2, 1, 2])
        _eval_record(full, "avdc", task, [4, 4, 5, 5])
        _eval_record(scale / "eval", "ours", task, [3, 4, 3, 4])  # +2 on every trial
    (scale / "subset.json").write_text(json.dumps({"episode_share_all": 0.65}))
    points = ablations.load_data_scale(full, scale, ["avdc", "ours"], "28%", TASKS)
    assert [p["value"] for p in points] == ["avdc 100%", "avdc 28%", "ours 100%", "ours 28%"]
    assert points[1]["status"] == "not run" and "make data-scale" in points[1]["detail"]
    s = ablations.summarise({"data_scale": points}, TASKS)["data_scale"]
    assert s["default"] == "ours 100%"
    cell = s["points"]["ours 28%"]
    assert cell["against"] == "ours 100%" and cell["episode_share"] == 0.65
    for task in TASKS:
        assert cell[task]["vs_against"]["mean"] == pytest.approx(2.0) and cell[task]["vs_against"]["separated"]
    assert cell["normalised"] == pytest.approx(3.5 / 1.5)
    assert "vs_against" not in s["points"]["avdc 100%"]["push_bar"]  # the whole-data points: against the default
    md = ablations.markdown({"data_scale": s}, TASKS)
    assert "here 65 % of the episodes" in md and "vs ours 100%: worse on 2, better on 0 of 2" in md
    assert "| paper: ours 28% |" in md and "not run" in md


def test_a_data_scale_point_decoded_with_another_calibration_is_stale_not_paired(tmp_path):
    full, scale = tmp_path / "eval", tmp_path / "data_scale"
    for task in TASKS:
        _eval_record(full, "ours", task, [1, 2, 1, 2], calibration="new")
        _eval_record(full, "bc", task, [5, 6, 5, 6])  # no plans: no calibration stamp, still paired
        _eval_record(scale / "eval", "ours", task, [3, 4, 3, 4], calibration="old" if task == TASKS[0] else "new")
        _eval_record(scale / "eval", "bc", task, [6, 7, 6, 7])
    points = {p["value"]: p for p in ablations.load_data_scale(full, scale, ["ours", "bc"], "28%", TASKS)}
    assert points["ours 28%"]["status"] == "stale" and points["ours 28%"]["results"] == {}
    assert TASKS[0] in points["ours 28%"]["detail"] and "make data-scale" in points["ours 28%"]["detail"]
    assert points["bc 28%"]["status"] == "ok" and points["ours 100%"]["status"] == "ok"
    s = ablations.summarise({"data_scale": list(points.values())}, TASKS)["data_scale"]
    assert s["points"]["ours 28%"]["status"] == "stale" and s["points"]["ours 28%"]["normalised"] is None
    assert "stale" in ablations.markdown({"data_scale": s}, TASKS)


def test_a_data_scale_point_without_a_calibration_stamp_is_not_paired_with_stamped_ones(tmp_path):
    full, scale = tmp_path / "eval", tmp_path / "data_scale"
    for task in TASKS:
        _eval_record(full, "ours", task, [1, 2, 1, 2], calibration="new")
        _eval_record(scale / "eval", "ours", task, [3, 4, 3, 4])  # recorded before the stamp existed
        _eval_record(scale / "eval", "bc", task, [6, 7, 6, 7])  # no plans: no stamp either side, still paired
        _eval_record(full, "bc", task, [5, 6, 5, 6])
    points = {p["value"]: p for p in ablations.load_data_scale(full, scale, ["ours", "bc"], "28%", TASKS)}
    assert points["ours 28%"]["status"] == "stale" and points["ours 28%"]["results"] == {}
    assert "not recorded" in points["ours 28%"]["detail"] and "make data-scale" in points["ours 28%"]["detail"]
    assert points["bc 28%"]["status"] == "ok" and set(points["bc 28%"]["results"]) == set(TASKS)
    s = ablations.summarise({"data_scale": list(points.values())}, TASKS)["data_scale"]
    assert s["points"]["ours 28%"]["normalised"] is None
    assert "not recorded" in ablations.markdown({"data_scale": s}, TASKS)
