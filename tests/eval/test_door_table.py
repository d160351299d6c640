"""The door's table (ise.eval.door, issue 24 part 2): success of the one replanning attempt over the scenes
whose shared attempt 0 failed, paired between ours and the naive planner, and its appendix rendering."""

from __future__ import annotations

import pytest

from ise.eval.door import door_summary
from ise.eval.metrics import replans_summary
from ise.eval.tables import door_markdown


def _summary(replans, solved, n_candidates=4):
    s = replans_summary(replans, solved, 2)
    s.update(seeds=list(range(700_000, 700_000 + len(replans))), n_candidates=n_candidates)
    return s


def test_success_is_counted_over_the_initial_failures_only_and_paired():
    # 6 scenes: attempt 0 solved scenes 0 and 3 for both (it is shared); the other 4 are initial failures
    ours = _summary([0, 1, 1, 0, 1, 1], [True, True, True, True, True, False])
    naive = _summary([0, 1, 1, 0, 1, 1], [True, False, True, True, False, False], n_candidates=1)
    t = door_summary({"ours": ours, "avdc": naive}, 0.1)
    assert t["n_scenes"] == 6 and t["n_initial_failures"] == 4
    assert t["methods"]["ours"]["success"] == pytest.approx(0.75) and t["methods"]["ours"]["n"] == 4
    assert t["methods"]["naive"]["success"] == pytest.approx(0.25)
    d = t["ours_minus_naive"]
    assert d["n"] == 4 and d["mean"] == pytest.approx(0.5) and d["n_pos"] == 2 and d["n_neg"] == 0
    assert t["first_attempt"]["success"] == pytest.approx(2 / 6)
    assert t["paper"] == {"ours": {"success": 0.75, "n": 20}, "naive": {"success": 0.4, "n": 20}}
    assert t["random_reference"] == 0.5 and t["n_candidates"] == 4 and t["first_frame_noise"] == 0.1
    md = door_markdown(t)
    assert "| ours | 0.75 ± 0.25 | 4 | 0.75 (15 / 20) |" in md and "| naive | 0.25 ± 0.25 | 4 | 0.40 (8 / 20) |" in md
    assert "σ = 0.1" in md and "+0.50 ± 0.29" in md


def test_the_methods_must_share_their_scenes_and_attempt_0():
    ours = _summary([0, 1, 1], [True, True, False])
    with pytest.raises(ValueError, match="different door scenes"):
        other = _summary([0, 1, 1], [True, True, False])
        other["seeds"] = [1, 2, 3]
        door_summary({"ours": ours, "avdc": other}, 0.1)
    with pytest.raises(ValueError, match="disagree"):
        door_summary({"ours": ours, "avdc": _summary([1, 0, 1], [False, True, False])}, 0.1)
    with pytest.raises(ValueError, match="max_attempts 2"):
        s3 = replans_summary([0, 2, 1], [True, False, True], 3)
        s3.update(seeds=ours["seeds"])
        door_summary({"ours": s3, "avdc": s3}, 0.1)
