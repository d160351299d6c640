"""The appendix's noisy-background table: a row per rejection distance (and the variants beside) with the
paper's row beside, "masking helps" as masked − whole-frame paired by seed, rows not run said so."""

from __future__ import annotations

import pytest

from ise.eval.report import noisy_backgrounds_summary
from ise.eval.tables import noisy_backgrounds_markdown
from ise.params import NoisyBackgroundsParams, load_section

TASKS = ["slide_brick", "open_box"]


def _rec(replans: list[int], seeds: list[int] | None = None) -> dict:
    return {"replans": replans, "solved": [r < 13 for r in replans], "max_attempts": 14,
            "seeds": seeds or list(range(200_000, 200_000 + len(replans)))}


def test_masking_pairs_each_masked_distance_with_its_whole_frame_one():
    rows = {"none": {"slide_brick": _rec([6, 8, 7, 9]), "open_box": _rec([2, 1, 3, 2])},
            "l2": {"slide_brick": _rec([5, 7, 6, 8]), "open_box": _rec([1, 1, 2, 2])},
            "masked_l2": {"slide_brick": _rec([3, 4, 4, 5]), "open_box": _rec([1, 1, 2, 2])},
            "dinov2": "DINOv2 weights not found in the HF cache"}
    s = noisy_backgrounds_summary(rows, {"avdc": {"slide_brick": _rec([9, 13, 9, 11]), "open_box": _rec([2, 2, 3, 3])}},
                                  TASKS, "pixel_noise")
    assert set(s["table"]) == {"none", "l2", "masked_l2", "avdc"} and s["not_run"] == {"dinov2": rows["dinov2"]}
    assert s["table"]["l2"]["slide_brick"]["replans_mean"] == pytest.approx(6.5)
    m = s["masking"]["masked_l2 − l2"]  # features rows absent: only the L2 pair
    assert list(s["masking"]) == ["masked_l2 − l2"]
    assert m["slide_brick"]["mean"] == pytest.approx(-2.5) and m["slide_brick"]["separated"]
    assert m["open_box"]["mean"] == 0.0 and not m["open_box"]["separated"]
    assert s["minus_none"]["l2"]["slide_brick"]["mean"] == pytest.approx(-1.0)
    assert s["paper"]["masked_l2"] == {"row": "Seg + L2", "slide_brick": 4.53, "open_box": 1.65}
    assert "avdc" not in s["paper"]  # no paper row beside avdc
    md = noisy_backgrounds_markdown(s)
    assert "| masked_l2 | 4.00 ± 0.41 (T = 4) [Seg + L2: 4.53] | 1.50 ± 0.29 (T = 4) [Seg + L2: 1.65] |" in md
    assert "| masked_l2 − l2 (paired) | -2.50 ± 0.29 * | +0.00 ± 0.00 |" in md
    assert s["rows"] == ["none", "l2", "masked_l2", "dinov2", "avdc"]  # the params' order, kept through JSON
    assert md.index("| none |") < md.index("| l2 |") < md.index("| masked_l2 |") < md.index("| avdc |")
    assert "| dinov2 | not run [DINO: 5.56] | not run [DINO: 1.65] |" in md and "`dinov2` not run: DINOv2 weights not found" in md


def test_rows_of_other_seeds_do_not_pair():
    rows = {"l2": {t: _rec([1, 2]) for t in TASKS}, "masked_l2": {t: _rec([1, 2], seeds=[3, 4]) for t in TASKS}}
    with pytest.raises(ValueError, match="different seeds"):
        noisy_backgrounds_summary(rows, {}, TASKS, "pixel_noise")


def test_the_params_take_a_noisy_background_and_video_variants_beside():
    p = load_section("params.yaml", "noisy_backgrounds")
    assert p.n_trials >= 30 and len(p.distances) >= 5 and p.tasks == ["slide_brick", "open_box"]  # the issue's table
    for bad, match in (({"background": "plain"}, "Table 1 itself"), ({"beside": ["bc"]}, "trained policy"),
                       ({"beside": ["ours"]}, "rows' own"), ({"distances": ["l1"]}, "distances")):
        with pytest.raises(ValueError, match=match):
            NoisyBackgroundsParams.model_validate(bad)
