"""The appendix's latent-context table: rows from the evaluate results, paired against ours on the same
seeds, normalised as Table 1, the rows not run marked, the paper beside."""

from __future__ import annotations

import pytest

from ise.eval.report import latent_context_summary
from ise.eval.tables import latent_context_markdown

TASKS = ["push_bar", "open_box"]


def _rec(replans: list[int], seeds: list[int] | None = None) -> dict:
    n = len(replans)
    mean = sum(replans) / n
    sd = (sum((r - mean) ** 2 for r in replans) / (n - 1)) ** 0.5
    return {"replans": replans, "seeds": seeds or list(range(200_000, 200_000 + n)), "replans_mean": mean,
            "replans_sem": sd / n**0.5, "n_trials": n}


def test_rows_pair_with_ours_and_normalise_as_table1():
    results = {"ours": {"push_bar": _rec([2, 3, 4, 3]), "open_box": _rec([0, 1, 0, 1])},
               "pearl_ac": {"push_bar": _rec([8, 9, 13, 10]), "open_box": _rec([1, 1, 2, 2])}}
    table = latent_context_summary(results, TASKS)
    assert set(table["not_run"]) == {"hipmdp_ac", "hipmdp_ise", "pearl_ise"}
    assert table["pearl_ac"]["push_bar"] == {"replans_mean": 10.0, "replans_sem": pytest.approx(1.0801, abs=1e-4),
                                             "n_trials": 4}
    assert table["normalised"]["pearl_ac"] == pytest.approx((10.0 / 3.0 + 1.5 / 0.5) / 2)
    assert table["normalised"]["ours"] == 1.0
    d = table["paired_vs_ours"]["pearl_ac"]["push_bar"]
    assert d["mean"] == pytest.approx(7.0) and d["separated"]
    assert table["paper"]["pearl_ac"]["turn_faucet"] == 2.57 and table["paper"]["ours"]["normalised"] == 1.0
    md = latent_context_markdown(table, TASKS)
    assert "| PEARL-AC | 10.00 ± 1.08 (8.64) | 1.50 ± 0.29 (13.09) | 3.17 (3.73) |" in md
    assert "| HiP-MDP-AC | not run (8.65) | not run (13.01) | – (5.10) |" in md
    assert "| PEARL-AC − Ours (paired) | +7.00 ± " in md


def test_trials_of_other_seeds_do_not_pair():
    results = {"ours": {t: _rec([1, 2]) for t in TASKS},
               "hipmdp_ac": {"push_bar": _rec([3, 4], seeds=[5, 6]), "open_box": _rec([3, 4])}}
    with pytest.raises(ValueError, match="different seeds"):
        latent_context_summary(results, TASKS)


def test_each_ise_row_is_paired_with_its_ac_row_per_task_and_overall():
    ours = {"push_bar": _rec([2, 3, 4, 3]), "open_box": _rec([1, 1, 0, 2])}
    results = {"ours": ours, "pearl_ac": {"push_bar": _rec([8, 9, 13, 10]), "open_box": _rec([1, 1, 2, 2])},
               "pearl_ise": {"push_bar": _rec([4, 5, 5, 6]), "open_box": _rec([1, 2, 1, 2])}}
    table = latent_context_summary(results, TASKS)
    d = table["ise_vs_ac"]["pearl_ise"]
    assert set(table["ise_vs_ac"]) == {"pearl_ise"}  # hipmdp's rows were not run
    assert d["per_task"]["push_bar"]["mean"] == pytest.approx(-5.0) and d["per_task"]["open_box"]["mean"] == 0.0
    # overall: the difference of the normalised rows, (−5 / 3 + 0 / 1) / 2, its s.e. from the tasks' paired s.e.
    assert d["normalised_difference"]["mean"] == pytest.approx((-5.0 / 3.0) / 2)
    assert d["normalised_difference"]["mean"] == pytest.approx(table["normalised"]["pearl_ise"] - table["normalised"]["pearl_ac"])
    se = ((d["per_task"]["push_bar"]["sem"] / 3.0) ** 2 + (d["per_task"]["open_box"]["sem"] / 1.0) ** 2) ** 0.5 / 2
    assert d["normalised_difference"]["sem"] == pytest.approx(se)
    assert "| PEARL-ISE − PEARL-AC (paired) | -5.00 ± " in latent_context_markdown(table, TASKS)


def test_each_ac_row_is_paired_with_ours_overall_on_the_normalised_scale():
    """The paper's first claim overall: a row's normalised replans − ours' 1.0, its s.e. from the tasks'
    paired differences (ours' means fixed), in the paired row's last column."""
    ours = {"push_bar": _rec([2, 3, 4, 3]), "open_box": _rec([1, 1, 0, 2])}
    results = {"ours": ours, "hipmdp_ac": {"push_bar": _rec([8, 9, 13, 10]), "open_box": _rec([1, 2, 1, 2])}}
    table = latent_context_summary(results, TASKS)
    o = table["overall_vs_ours"]["hipmdp_ac"]
    assert o["mean"] == pytest.approx(table["normalised"]["hipmdp_ac"] - 1.0)
    assert o["mean"] == pytest.approx((7.0 / 3.0 + 0.5 / 1.0) / 2)
    pairs = table["paired_vs_ours"]["hipmdp_ac"]
    se = ((pairs["push_bar"]["sem"] / 3.0) ** 2 + (pairs["open_box"]["sem"] / 1.0) ** 2) ** 0.5 / 2
    assert o["sem"] == pytest.approx(se) and o["separated"] == (o["mean"] > 2 * se)
    row = next(line for line in latent_context_markdown(table, TASKS).splitlines()
               if line.startswith("| HiP-MDP-AC − Ours (paired) |"))
    assert row.endswith(f"| {o['mean']:+.2f} ± {o['sem']:.2f}{' *' if o['separated'] else ''} |")
    assert "overall_vs_ours" not in latent_context_summary({"hipmdp_ac": results["hipmdp_ac"]}, TASKS)


def test_the_two_claims_are_decided_in_words_from_the_paired_differences():
    ours = {"push_bar": _rec([2, 3, 4, 3]), "open_box": _rec([1, 1, 0, 2])}
    results = {"ours": ours, "pearl_ac": {"push_bar": _rec([8, 9, 13, 10]), "open_box": _rec([1, 2, 1, 2])},
               "pearl_ise": {"push_bar": _rec([2, 3, 4, 4]), "open_box": _rec([1, 1, 0, 2])}}
    md = latent_context_markdown(latent_context_summary(results, TASKS), TASKS)
    assert "- ours < PEARL-AC: separated on 1 of 2 tasks (push_bar); overall yes (+1.42 ± " in md
    assert "- PEARL-ISE < PEARL-AC overall: yes (-1.38 ± " in md  # (−6.75 / 3 − 0.5 / 1) / 2
    assert "HiP-MDP" not in md.split("conclusions, as measured")[1]  # not run: no claim


def _write(path, replans: list[int], calibration: str | None = None) -> None:
    import json

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({**_rec(replans), "variant": path.parent.name, "task": path.stem,
                                "action_calibration_sha1": calibration}))


def test_the_report_reads_make_latents_records_beside_the_evaluate_stages_ours(tmp_path, load_script):
    import json

    stage = load_script("stages/report.py")
    ev, latent, out = tmp_path / "eval", tmp_path / "latent" / "eval", tmp_path / "tables"
    out.mkdir()
    for t in TASKS:
        _write(ev / "ours" / f"{t}.json", [2, 3, 4, 3], "new")
    # nothing run yet: every latent row is 'not run', with the command that runs them
    stage.write_appendix(out, tmp_path / "none.json", tmp_path / "none.json", ev, TASKS, latent_dir=latent)
    data = json.loads((out / "appendix.json").read_text())["latent_context"]
    assert set(data["not_run"]) == {"hipmdp_ac", "pearl_ac", "hipmdp_ise", "pearl_ise"} and data["stale"] == []
    assert "`make latent`" in (out / "appendix.md").read_text()
    # an old evaluate record of pearl_ac (when the rows were in the default) loses to make latent's
    _write(ev / "pearl_ac" / "push_bar.json", [13, 13, 13, 13])
    _write(ev / "pearl_ac" / "open_box.json", [13, 13, 13, 13])
    for t in TASKS:
        _write(latent / "pearl_ac" / f"{t}.json", [8, 9, 13, 10])  # a policy decodes no plan: no stamp
        _write(latent / "pearl_ise" / f"{t}.json", [3, 3, 4, 4], "old" if t == "open_box" else "new")
    stage.write_appendix(out, tmp_path / "none.json", tmp_path / "none.json", ev, TASKS, latent_dir=latent)
    data = json.loads((out / "appendix.json").read_text())["latent_context"]
    assert data["pearl_ac"]["push_bar"]["replans_mean"] == 10.0 and set(data["not_run"]) == {"hipmdp_ac", "hipmdp_ise"}
    assert data["paired_vs_ours"]["pearl_ise"]["push_bar"]["mean"] == pytest.approx(0.5)
    assert data["stale"] == ["pearl_ise/open_box"]  # decoded with another action calibration than ours
    assert "**Stale**: pearl_ise/open_box" in (out / "appendix.md").read_text()
