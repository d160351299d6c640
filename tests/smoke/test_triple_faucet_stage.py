"""Three faucets in sequence (issue 23): what a failure can show, the nested sizes, and both stages of
experiments/triple_faucet/dvc.yaml on one real layout (64 episodes), as subprocesses with a real MLflow
store; then the report's appendix from the summary."""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ise.envs.spec import FAUCETS_MODES
from ise.eval.tables import triple_faucet_appendix, triple_faucet_markdown
from ise.eval.triple_faucet import ceiling, first_jam, object_order, query_scene, size_label, summarise

ROOT = Path(__file__).resolve().parents[2]


def test_a_failure_shows_the_letters_up_to_the_first_jam():
    assert first_jam("ooo", "ooo") == 3 and first_jam("ooo", "coo") == 0 and first_jam("ooo", "oco") == 1
    assert first_jam("occ", "oco") == 2
    # guess ooo jams at faucet 1 under oco: o, then not o (c), the last letter unseen -> {oco, occ}
    assert ceiling("oco", "ooo", FAUCETS_MODES) == 0.5
    assert ceiling("coo", "ooo", FAUCETS_MODES) == 0.25  # jam at faucet 0: c?? -> 4 modes
    assert ceiling("ooc", "ooo", FAUCETS_MODES) == 1.0
    assert ceiling("ooc", "ooo", ["ooo", "coc"]) == 0.0  # no consistent object in the dataset
    assert ceiling("oco", "ooo", ["oco", "oco", "occ"]) == pytest.approx(2 / 3)  # counts objects, not modes
    # a uniform wrong guess over a dataset holding every mode: 4/7 * 1/4 + 2/7 * 1/2 + 1/7 * 1 = 3/7
    pairs = [(t, g) for t, g in itertools.product(FAUCETS_MODES, FAUCETS_MODES) if t != g]
    assert np.mean([ceiling(t, g, FAUCETS_MODES) for t, g in pairs]) == pytest.approx(3 / 7)


def test_sizes_are_nested_and_every_layout_adds_each_mode_once():
    order = object_order(24, seed=0)
    assert sorted(order) == list(range(24)) and order != list(range(24))
    for layout in range(3):
        assert sorted(order[8 * layout : 8 * layout + 8]) == list(range(8 * layout, 8 * layout + 8))
    assert object_order(24, seed=0) == order and object_order(24, seed=1) != order
    with pytest.raises(ValueError, match="whole number of layouts"):
        object_order(12)
    assert size_label(2) == "(2, 14)" and size_label(120) == "(120, 840)"
    scenes = [query_scene(600_000, i) for i in range(16)]
    assert [s[1] for s in scenes[:8]] == list(FAUCETS_MODES) and all(g != t for _, t, g in scenes)
    assert len({g for _, _, g in scenes}) > 2  # the wrong guess is drawn, not fixed


def _rec(i: int, jam: int, a: dict, b: dict) -> dict:
    return {"i": i, "jam": jam, "(1, 7)": a, "(8, 56)": b}


def test_the_summary_pairs_sizes_over_the_same_queries():
    row = lambda e, r, c: {"exact_match": e, "nearest": float(e > 0.5), "random": r, "ceiling": c}  # noqa: E731
    recs = [_rec(0, 0, row(0.1, 0.1, 0.25), row(0.3, 0.125, 0.25)), _rec(1, 1, row(0.0, 0.0, 0.0), row(0.4, 0.125, 0.5)),
            _rec(2, 2, row(0.2, 0.1, 1.0), row(0.9, 0.125, 1.0)), _rec(3, 0, row(0.1, 0.1, 0.25), row(0.2, 0.125, 0.25))]
    s = summarise(recs, ["(1, 7)", "(8, 56)"])
    assert s["(8, 56)"]["exact_match"]["mean"] == pytest.approx(0.45) and s["(8, 56)"]["exact_match"]["n"] == 4
    assert "minus_previous" not in s["(1, 7)"]
    d = s["(8, 56)"]["minus_previous"]
    assert d["mean"] == pytest.approx(0.35) and d["n"] == 4 and d["separated"]
    assert s["(8, 56)"]["by_jam"]["0"] == {"exact_match": pytest.approx(0.25), "sem": pytest.approx(0.05), "n": 2,
                                           "ceiling": 0.25}
    summary = {"sizes": s, "labels": ["(1, 7)", "(8, 56)"], "tau": 0.1, "encoder": "pixels"}
    table = triple_faucet_appendix(summary)
    assert table["(8, 56)"]["exact_match"] == pytest.approx(0.45) and table["(8, 56)"]["n"] == 4
    assert table["paper"]["(120, 840)"] == 0.6766 and table["random"]["mean"] == pytest.approx(0.125)
    md = triple_faucet_markdown(summary)
    assert "| (8, 56) | 0.4500 ± 0.1555 | 0.1250 ± 0.0000 |" in md and "+0.3500 ± 0.1323 *" in md  # d = .2 .4 .7 .1: sd .2646


@pytest.mark.slow
@pytest.mark.sim
def test_the_pipeline_collects_measures_resumes_and_feeds_the_report(smoke_params, tmp_path):
    params = smoke_params(tmp_path / "params.yaml")
    env = {**os.environ, "MUJOCO_GL": "egl", "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path}/mlflow.db"}
    raw, out, state = tmp_path / "raw", tmp_path / "out", tmp_path / "state"
    collect = [sys.executable, "stages/triple_faucet_collect.py", "--params", str(params), "--out", str(raw),
               "--report", str(tmp_path / "collect.json")]
    subprocess.run(collect, cwd=ROOT, env=env, check=True, timeout=900, capture_output=True)
    report = json.loads((tmp_path / "collect.json").read_text())
    # one layout x 8 modes, all 8 guesses each: physics says which succeed (calibration: correct 1.00, wrong 0.00)
    assert report["episodes"] == 64 and report["objects"] == 8
    assert report["correct_attempt_success"] == 1.0 and report["wrong_attempt_success"] == 0.0
    measure = [sys.executable, "stages/triple_faucet.py", "--params", str(params), "--raw", str(raw),
               "--embeddings", str(tmp_path / "emb"), "--state", str(state), "--out", str(out)]
    subprocess.run(measure, cwd=ROOT, env=env, check=True, timeout=900, capture_output=True)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["labels"] == ["(2, 14)", "(8, 56)"]
    for label in summary["labels"]:
        s = summary["sizes"][label]
        assert s["exact_match"]["n"] == 3 and 0.0 <= s["exact_match"]["mean"] <= 1.0
        assert s["ceiling"]["mean"] <= 1.0
    assert summary["sizes"]["(8, 56)"]["random"]["mean"] == pytest.approx(0.125)  # every mode once
    assert np.load(tmp_path / "emb" / "2.npz")["keys"].shape == (16,)
    (records,) = state.glob("*/records.jsonl")
    assert len(records.read_text().splitlines()) == 3
    rec = json.loads(records.read_text().splitlines()[0])
    assert rec["seed"] >= 600_000 and rec["guess"] != rec["hidden"] and not rec["success"]
    # rerun: the shards and every query are kept, none recomputed
    run = subprocess.run(collect, cwd=ROOT, env=env, check=True, timeout=900, capture_output=True, text=True)
    assert "0 to collect" in run.stderr
    run = subprocess.run(measure, cwd=ROOT, env=env, check=True, timeout=900, capture_output=True, text=True)
    assert "3 queries kept" in run.stderr and len(records.read_text().splitlines()) == 3
    assert json.loads((out / "summary.json").read_text())["sizes"] == summary["sizes"]

    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path}/mlflow.db")
    runs = client.search_runs([client.get_experiment_by_name("triple_faucet-smoke").experiment_id])
    assert len(runs) == 2 and "objects_8/exact_match" in runs[0].data.metrics

    from stages.report import write_appendix

    tables = tmp_path / "tables"
    tables.mkdir()
    write_appendix(tables, tmp_path / "no_appearance.json", out / "summary.json")
    appendix = json.loads((tables / "appendix.json").read_text())
    assert set(appendix) == {"triple_faucet"}
    assert appendix["triple_faucet"]["(8, 56)"]["exact_match"] == summary["sizes"]["(8, 56)"]["exact_match"]["mean"]
    assert "Three faucets in sequence" in (tables / "appendix.md").read_text()
