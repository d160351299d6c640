"""The appendix's unseen-appearance replanning table: each variant's unseen trials paired with the evaluate
stage's default-appearance trials on the same seeds, over the same first T, and avdc − ours on each."""

from __future__ import annotations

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
