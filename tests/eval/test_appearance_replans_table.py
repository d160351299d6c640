"""The appendix's unseen-appearance replanning table: each variant's unseen trials paired with the evaluate
stage's default-appearance trials on the same seeds, over the same first T, and avdc − ours on each; the report
flags it stale where its plans were decoded with another action calibration than the evaluate stage's."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ise.eval.report import appearance_replans_summary
from ise.eval.tables import appearance_replans_markdown
from ise.params import AppearanceReplansParams, load_section

TASKS = ["push_bar", "open_box"]


def _rec(replans: list[int], seeds: list[int] | None = None, max_attempts: int = 14) -> dict:
    return {"replans": replans, "solved": [r < max_attempts - 1 for r in replans], "max_attempts": max_attempts,
            "seeds": seeds or list(range(200_000, 200_000 + len(replans)))}


def test_unseen_pairs_with_the_same_first_trials_of_the_default_appearance():
    unseen = {"ours": {"push_bar": _rec([3, 5, 4]), "open_box": _rec([1, 13, 1])},
              "avdc": {"push_bar": _rec([6, 7, 9]), "open_box": _rec([2, 2, 3])}}
    # Table 1 ran 4 trials: only its first 3 (the unseen run's T) enter the comparison
    seen = {"ours": {"push_bar": _rec([2, 3, 4, 0]), "open_box": _rec([0, 1, 0, 0])},
            "avdc": {"push_bar": _rec([5, 6, 7, 13]), "open_box": _rec([1, 1, 2, 13])}}
    s = appearance_replans_summary(unseen, seen, ["ours", "avdc"], TASKS, "randomized")
    assert s["max_replans"] == 13 and s["missing_seen"] == []
    assert s["ours"]["seen"]["push_bar"]["replans_mean"] == pytest.approx(3.0)
    assert s["ours"]["seen"]["push_bar"]["n_trials"] == 3
    assert s["ours"]["unseen"]["open_box"]["success_rate"] == pytest.approx(2 / 3)  # 13 replans: never solved
    d = s["ours"]["unseen_minus_seen"]["push_bar"]  # (1, 2, 0)
    assert d["mean"] == pytest.approx(1.0) and d["n"] == 3 and not d["separated"]
    assert s["avdc_minus_ours"]["unseen"]["push_bar"]["mean"] == pytest.approx((3 + 2 + 5) / 3)
    assert s["avdc_minus_ours"]["seen"]["push_bar"]["n"] == 4  # Table 1's own comparison, all its trials
    md = appearance_replans_markdown(s)
    assert "| ours, unseen | 4.00 ± 0.58 (T = 3) | 5.00 ± 4.00 (T = 3) |" in md
    assert "| ours, default | 3.00 ± 0.58 (T = 3) |" in md
    assert "| avdc − ours, unseen (paired) | +3.33 ± " in md and "max 13" in md


def test_trials_of_other_seeds_or_too_few_default_trials_are_refused():
    unseen = {"ours": {t: _rec([1, 2, 3]) for t in TASKS}}
    with pytest.raises(ValueError, match="different seeds"):
        appearance_replans_summary(unseen, {"ours": {t: _rec([1, 2, 3], seeds=[7, 8, 9]) for t in TASKS}},
                                   ["ours"], TASKS, "randomized")
    with pytest.raises(ValueError, match="fewer than the 3 unseen-appearance trials"):
        appearance_replans_summary(unseen, {"ours": {t: _rec([1, 2]) for t in TASKS}}, ["ours"], TASKS, "randomized")


def test_the_params_take_video_variants_and_an_unseen_appearance_only():
    assert AppearanceReplansParams().variants == ["ours", "avdc"]
    for bad, match in (({"variants": ["ours", "bc"]}, "policy baselines"), ({"variants": ["pearl_ise"]}, "policy"),
                       ({"appearance": "default"}, "Table 1 itself"), ({"appearance": "purple"}, "appearance")):
        with pytest.raises(ValueError, match=match):
            AppearanceReplansParams.model_validate(bad)
    assert load_section("params.yaml", "appearance_replans").n_trials >= 30  # the issue's T


def _write(path: Path, replans: list[int], calibration: str | None) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = {**_rec(replans), "task": path.stem, "variant": path.parent.name, "n_trials": len(replans),
           "replans_mean": sum(replans) / len(replans), "replans_sem": 0.5, "success_rate": 1.0}
    if calibration is not None:
        rec["action_calibration_sha1"] = calibration
    path.write_text(json.dumps(rec))


def test_the_report_flags_cells_decoded_with_another_calibration_than_the_evaluate_stages(tmp_path, load_script):
    stage = load_script("stages/report.py")
    mine, ev = tmp_path / "appearance_replans" / "eval", tmp_path / "eval"
    for v in ("ours", "avdc"):
        for t in TASKS:
            _write(ev / v / f"{t}.json", [1, 2, 3], "new")
            _write(mine / v / f"{t}.json", [3, 4, 5], "old" if (v, t) == ("ours", "open_box") else
                   (None if (v, t) == ("avdc", "push_bar") else "new"))
    assert stage.calibration_stale(mine, ev, ["ours", "avdc"], TASKS) == ["ours/open_box", "avdc/push_bar"]
    (ev / "avdc" / "open_box.json").unlink()  # no evaluate record: nothing to compare, not flagged
    assert stage.calibration_stale(mine, ev, ["ours", "avdc"], TASKS) == ["ours/open_box", "avdc/push_bar"]

    unseen = {v: {t: json.loads((mine / v / f"{t}.json").read_text()) for t in TASKS} for v in ("ours", "avdc")}
    summary = appearance_replans_summary(unseen, unseen, ["ours", "avdc"], TASKS, "randomized")
    (tmp_path / "appearance_replans" / "summary.json").write_text(json.dumps(summary))
    out = tmp_path / "tables"
    out.mkdir()
    stage.write_appendix(out, tmp_path / "none.json", tmp_path / "none.json", ev, TASKS,
                         tmp_path / "appearance_replans" / "summary.json")
    md = (out / "appendix.md").read_text()
    assert "**Stale**: ours/open_box, avdc/push_bar" in md and "make appearance-replans" in md
    assert json.loads((out / "appendix.json").read_text())["appearance_replans"]["stale"] == ["ours/open_box", "avdc/push_bar"]
