"""The appendix's larger-T pairs (`make power`): cells and paired differences of fresh-seed trials, the same
pairs on Table 1's trials beside them (never pooled), a clear error for missing records or unpaired seeds,
and `power.pairs` checked against `power.variants`."""

from __future__ import annotations

import json

import pytest

from ise.eval.report import power_summary
from ise.eval.tables import power_markdown
from ise.params import ParamsError, load_section


def _rec(variant: str, replans: list[int], seed0: int, max_replans: int = 13) -> dict:
    n = len(replans)
    mean = sum(replans) / n
    sd = (sum((r - mean) ** 2 for r in replans) / (n - 1)) ** 0.5
    return {"variant": variant, "task": "push_bar", "replans": replans, "seeds": list(range(seed0, seed0 + n)),
            "solved": [r < max_replans for r in replans], "replans_mean": mean, "replans_sem": sd / n**0.5,
            "n_trials": n}


def test_pairs_are_paired_per_seed_and_table1_is_beside_not_pooled():
    fresh = {"avdc": {"push_bar": _rec("avdc", [9, 13, 7, 11, 13, 8], 800_000)},
             "ours": {"push_bar": _rec("ours", [5, 13, 4, 6, 9, 8], 800_000)}}
    table1 = {"avdc": {"push_bar": _rec("avdc", [2, 3], 200_000)}, "ours": {"push_bar": _rec("ours", [3, 3], 200_000)}}
    s = power_summary(fresh, ["avdc", "ours"], ["push_bar"], [("avdc", "ours")], 800_000, table1)
    d = s["pairs"]["avdc - ours"]["push_bar"]
    # differences 4, 0, 3, 5, 4, 0: mean 8 / 3, two ties
    assert d["mean"] == pytest.approx(8 / 3) and (d["n_pos"], d["n_neg"], d["n_zero"], d["n"]) == (4, 0, 2, 6)
    assert d["separated"] and d["sem"] == pytest.approx(0.8819, abs=1e-4)  # sd 2.160 / √6
    t1 = s["table1_pairs"]["avdc - ours"]["push_bar"]
    assert t1["mean"] == pytest.approx(-0.5) and t1["n"] == 2  # Table 1's own trials, not the fresh ones
    assert s["cells"]["avdc"]["push_bar"]["success_rate"] == pytest.approx(4 / 6)
    md = power_markdown(s)
    assert "| avdc | 10.17 ± 1.05 (67%) |" in md
    assert "| avdc − ours | +2.67 ± 0.88 * (4+ 0− 2=; T = 6) |" in md
    assert "| avdc − ours, Table 1's trials | -0.50 ± 0.50 (0+ 1− 1=; T = 2) |" in md
    assert "seeds from 800000" in md


def test_missing_records_and_unpaired_seeds_are_refused():
    ours = {"push_bar": _rec("ours", [1, 2, 3], 800_000)}
    with pytest.raises(ValueError, match="no records for avdc/push_bar"):
        power_summary({"ours": ours}, ["avdc", "ours"], ["push_bar"], [("avdc", "ours")], 800_000)
    avdc = {"push_bar": _rec("avdc", [4, 5, 6], 200_000)}
    with pytest.raises(ValueError, match="different seeds"):
        power_summary({"ours": ours, "avdc": avdc}, ["avdc", "ours"], ["push_bar"], [("avdc", "ours")], 800_000)


def test_pairs_must_name_evaluated_variants(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text(json.dumps({"power": {"variants": ["avdc", "ours"], "pairs": [["avdc", "ours_posterior"]]}}))
    with pytest.raises(ParamsError, match="ours_posterior"):
        load_section(path, "power")
    path.write_text(json.dumps({"power": {"variants": ["avdc", "ours"], "pairs": [["avdc", "ours"]], "n_trails": 5}}))
    with pytest.raises(ParamsError, match="n_trails"):
        load_section(path, "power")


def test_the_report_appends_the_table_or_says_how_to_run_it(tmp_path):
    from stages.report import write_appendix

    fresh = {v: {"push_bar": _rec(v, r, 800_000)} for v, r in (("avdc", [9, 13, 7]), ("ours", [5, 13, 4]))}
    summary = tmp_path / "power" / "summary.json"
    summary.parent.mkdir()
    summary.write_text(json.dumps(power_summary(fresh, ["avdc", "ours"], ["push_bar"], [("avdc", "ours")], 800_000)))
    out = tmp_path / "tables"
    out.mkdir()
    write_appendix(out, tmp_path / "no_appearance.json", tmp_path / "no_triple_faucet.json", power_summary=summary)
    assert "| avdc − ours | +2.33 ± " in (out / "appendix.md").read_text()
    assert json.loads((out / "appendix.json").read_text())["power"]["pairs"]["avdc - ours"]["push_bar"]["n"] == 3
    write_appendix(out, tmp_path / "no_appearance.json", tmp_path / "no_triple_faucet.json",
                   power_summary=tmp_path / "absent.json")
    assert "not run" in (out / "appendix.md").read_text() and "`make power`" in (out / "appendix.md").read_text()
