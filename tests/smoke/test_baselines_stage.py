"""Smoke test: the baselines stage, then evaluate with the bc / cql variants and report, as subprocesses on
the tiny real collection (smoke params, push bar and open box), with a real MLflow store. No video model."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TASKS = ["push_bar", "open_box"]

pytestmark = [pytest.mark.slow, pytest.mark.sim]


def _run(args, tmp_path, check=True):
    env = {**os.environ, "MUJOCO_GL": "egl", "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path}/mlflow.db"}
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=env, check=check, timeout=900,
                          capture_output=not check, text=True)


def test_baselines_then_evaluate_and_report(tiny_data, smoke_params, tmp_path):
    params = smoke_params(tmp_path / "params.yaml", baselines={"tasks": TASKS},
                          evaluate={"variants": ["bc", "cql"], "tasks": TASKS},
                          report={"variants": ["cql", "bc"], "reference": "bc"})
    out, metrics = tmp_path / "baselines", tmp_path / "baselines.json"
    stage = ["stages/baselines.py", "--params", str(params), "--raw", str(tiny_data["raw"]),
             "--embeddings", str(tiny_data["emb"]), "--out", str(out), "--metrics", str(metrics)]
    _run(stage, tmp_path)
    m = json.loads(metrics.read_text())
    assert set(m["results"]) == {"bc", "cql"} and set(m["results"]["cql"]) == set(TASKS)
    assert m["results"]["cql"]["open_box"]["d3rlpy_class"] == "DiscreteCQL" and m["stage_seconds"] > 0
    assert m["results"]["bc"]["push_bar"]["guess_check"]["heldout"]["n"] > 0
    for algo in ("bc", "cql"):
        for task in TASKS:
            assert {p.name for p in (out / algo / task).iterdir()} == {"model.d3", "obs.npz", "meta.json"}
    stamp = (out / "bc" / "push_bar" / "model.d3").stat().st_mtime_ns
    _run(stage, tmp_path)  # resumes: every (algo, task) is kept
    assert (out / "bc" / "push_bar" / "model.d3").stat().st_mtime_ns == stamp

    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path}/mlflow.db")
    runs = client.search_runs([client.get_experiment_by_name("baselines-smoke").experiment_id])
    assert sorted(r.info.run_name for r in runs) == sorted(f"{a}/{t}" for a in ("bc", "cql") for t in TASKS)
    assert any(k.startswith("train/") for k in runs[0].data.metrics)

    # the closed loop with the policies: no video model exists, none is needed
    ev = ["stages/evaluate.py", "--params", str(params), "--models", str(tmp_path / "no_models"), "--embeddings",
          str(tiny_data["emb"]), "--raw", str(tiny_data["raw"]), "--baselines", str(out), "--state",
          str(tmp_path / "eval_state"), "--out", str(tmp_path / "eval")]
    _run(ev, tmp_path)
    for variant in ("bc", "cql"):
        for task in TASKS:
            r = json.loads((tmp_path / "eval" / variant / f"{task}.json").read_text())
            assert r["n_trials"] == 2 and 0 <= r["replans_mean"] <= 1 and r["variant"] == variant
            assert r["seconds_per_replan"]["policy"] > 0 and r["seconds_per_replan"]["sampler"] == 0
    (setting,) = (tmp_path / "eval_state").iterdir()
    assert json.loads((setting / "params.json").read_text())["kind"] == "policy"
    runs = client.search_runs([client.get_experiment_by_name("evaluate-smoke").experiment_id])
    assert len([r for r in runs if "mlflow.parentRunId" not in r.data.tags]) == 4 and len(runs) == 4 + 4 * 2
    child = next(r for r in runs if r.info.run_name == "cql/open_box/trial000")
    assert any(a.path == "gifs" for a in client.list_artifacts(child.info.run_id))

    _run(["stages/report.py", "--params", str(params), "--eval", str(tmp_path / "eval"),
          "--calibration", "reports/calibration/summary.json", "--conditioning", str(tmp_path / "none.json"),
          "--sweeps", str(tmp_path / "no_sweeps"), "--data-scale", str(tmp_path / "no_data_scale"),
          "--latent", str(tmp_path / "no_latent"),
          "--figures", str(tmp_path / "figures"), "--out", str(tmp_path / "tables")], tmp_path)
    table = (tmp_path / "tables" / "main.md").read_text()
    assert "| cql |" in table and "| paper: CQL | 400 | 9.96 ± 0.20 |" in table and "| paper: BC |" in table
    abl = json.loads((tmp_path / "tables" / "ablations.json").read_text())  # nothing of the repo's reports read
    assert abl["data_scale"]["points"]["ours 28%"]["status"] == "not run" and (tmp_path / "figures" / "ablations.png").exists()

    # bad input: the embeddings of another encoder were never made
    bad = smoke_params(tmp_path / "bad.yaml", baselines={"tasks": TASKS, "encoder": "r3m"})
    proc = _run([*stage[:2], str(bad), *stage[3:]], tmp_path, check=False)
    assert proc.returncode != 0 and "r3m/push_bar.npz are missing" in proc.stderr and "dvc repro encode" in proc.stderr
