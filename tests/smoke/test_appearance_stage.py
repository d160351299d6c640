"""The appearance stage (retrieval under an unseen object appearance) on the tiny real collection, as a
subprocess with a real MLflow store; then the report's appendix from its summary."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ise.eval.appearance import summarise
from ise.constants import APPEARANCE_ROWS
from ise.eval.tables import appearance_appendix, appearance_markdown

ROOT = Path(__file__).resolve().parents[2]
TASKS = ["push_bar", "open_box"]


def _records(task: str, seen: list[float], unseen: list[float], random: float) -> list[dict]:
    return [{"task": task, "i": i, "random": random, "seen": s, "unseen": u, "seen_nearest": s, "unseen_nearest": u}
            for i, (s, u) in enumerate(zip(seen, unseen))]


def test_the_summary_pairs_seen_and_unseen_on_the_same_scenes():
    recs = _records("push_bar", [0.02, 0.04, 0.03, 0.05], [0.05, 0.06, 0.06, 0.07], 0.1) + _records(
        "open_box", [0.0, 0.0, 0.0, 1.0], [0.0, 1.0, 0.0, 1.0], 0.5) + [{"task": "open_box", "i": 4, "skipped": "x"}]
    s = summarise(recs, TASKS)
    assert s["push_bar"]["seen"]["error"] == pytest.approx(0.035) and s["push_bar"]["random"]["error"] == pytest.approx(0.1)
    d = s["push_bar"]["unseen_minus_seen"]
    assert d["mean"] == pytest.approx(0.025) and d["separated"] and d["n"] == 4
    assert s["open_box"]["skipped"] == 1 and s["open_box"]["seen"]["n"] == 4 and not s["open_box"]["continuous"]
    summary = {"tasks": s, "tau": 0.1, "encoder": "pixels"}
    table = appearance_appendix(summary)
    assert set(APPEARANCE_ROWS) <= set(table) and table["seen"]["push_bar"]["n"] == 4
    assert table["paper"]["unseen"]["open_box"] == 0.07
    assert s["push_bar"]["unseen_minus_random"]["mean"] == pytest.approx(-0.04)
    md = appearance_markdown(summary)
    assert "| ISE-Unseen | 0.0600 ± 0.0041 (0.0693) |" in md and "+0.0250 ± 0.0029 *" in md
    with pytest.raises(ValueError, match="no scene with a failing guess"):
        summarise([{"task": "push_bar", "i": 0, "skipped": "x"}], ["push_bar"])


@pytest.mark.slow
@pytest.mark.sim
def test_the_stage_measures_resumes_and_feeds_the_report(tiny_data, smoke_params, tmp_path):
    params = smoke_params(tmp_path / "params.yaml", appearance={"tasks": TASKS, "n_trials": 3})
    env = {**os.environ, "MUJOCO_GL": "egl", "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path}/mlflow.db"}
    out, state = tmp_path / "appearance", tmp_path / "state"
    cmd = [sys.executable, "stages/appearance.py", "--params", str(params), "--embeddings", str(tiny_data["emb"]),
           "--state", str(state), "--out", str(out)]
    subprocess.run(cmd, cwd=ROOT, env=env, check=True, timeout=900, capture_output=True)
    summary = json.loads((out / "summary.json").read_text())
    for task in TASKS:
        s = summary["tasks"][task]
        assert s["seen"]["n"] + s["skipped"] == 3 and s["seen"]["n"] >= 2
        for row in APPEARANCE_ROWS:
            assert 0.0 <= s[row]["error"] <= (1.0 if task == "open_box" else 0.4)
    assert summary["tasks"]["open_box"]["random"]["error"] == pytest.approx(0.5, abs=0.1)  # two modes, balanced data
    (records,) = state.glob("*/records.jsonl")
    lines = records.read_text().splitlines()
    assert len(lines) == 6
    rec = json.loads(lines[0])
    assert {"seed", "hidden", "guess", "seen", "unseen", "random"} <= set(rec)
    assert rec["seed"] >= 400_000 and rec["guess"] != rec["hidden"]
    # rerun: every scene is kept, none is recomputed
    run = subprocess.run(cmd, cwd=ROOT, env=env, check=True, timeout=900, capture_output=True, text=True)
    assert "6 scenes kept" in run.stderr and len(records.read_text().splitlines()) == 6
    assert json.loads((out / "summary.json").read_text())["tasks"] == summary["tasks"]

    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path}/mlflow.db")
    runs = client.search_runs([client.get_experiment_by_name("appearance-smoke").experiment_id])
    assert len(runs) == 2 and "push_bar/seen" in runs[0].data.metrics

    from stages.report import write_appendix

    tables = tmp_path / "tables"
    tables.mkdir()
    write_appendix(tables, out / "summary.json", tmp_path / "no_triple_faucet.json")
    appendix = json.loads((tables / "appendix.json").read_text())["appearance"]
    assert appendix["unseen"]["push_bar"]["error"] == summary["tasks"]["push_bar"]["unseen"]["error"]
    assert "ISE-Unseen" in (tables / "appendix.md").read_text()
    write_appendix(tables, tmp_path / "absent.json", tmp_path / "no_triple_faucet.json")
    assert "not run" in (tables / "appendix.md").read_text() and json.loads((tables / "appendix.json").read_text()) == {}
    assert np.isfinite(appendix["unseen_minus_seen"]["push_bar"]["mean"])
