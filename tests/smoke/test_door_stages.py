"""The push-or-pull door's pipeline (issue 24 part 2): both stages of experiments/door/dvc.yaml on two real
layouts (8 episodes), as subprocesses with a real MLflow store."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ise.action import load_calibration
from ise.data.index import read_index

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
@pytest.mark.sim
def test_the_door_is_collected_resumed_and_its_decoder_fitted_and_measured(smoke_params, tmp_path):
    params = smoke_params(tmp_path / "params.yaml")
    env = {**os.environ, "MUJOCO_GL": "egl", "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path}/mlflow.db"}
    raw = tmp_path / "raw"
    collect = [sys.executable, "stages/door_collect.py", "--params", str(params), "--out", str(raw),
               "--report", str(tmp_path / "collect.json")]
    subprocess.run(collect, cwd=ROOT, env=env, check=True, timeout=900, capture_output=True)
    report = json.loads((tmp_path / "collect.json").read_text())
    # one training and one held-out layout x 2 modes x (the other mode's guess, its own): physics decides
    for split in ("train", "test"):
        assert report[split]["videos"] == 4 and report[split]["successes"] == 2 and report[split]["layouts"] == 1
        assert report[split]["correct_attempt_success"] == 1.0 and report[split]["wrong_attempt_success"] == 0.0
    index = read_index(raw / "index.parquet")
    assert set(index["task"]) == {"open_door"} and index["seed"].min() >= 60_000  # ALL_TASKS index 6
    run = subprocess.run(collect, cwd=ROOT, env=env, check=True, timeout=900, capture_output=True, text=True)
    assert "0 to collect" in run.stderr

    action = [sys.executable, "stages/door_action.py", "--params", str(params), "--raw", str(raw),
              "--calibration", str(tmp_path / "calibration.json"), "--report", str(tmp_path / "action.json")]
    subprocess.run(action, cwd=ROOT, env=env, check=True, timeout=900, capture_output=True)
    a = json.loads((tmp_path / "action.json").read_text())
    assert a["n_train_videos"] == 4 and a["n_test_videos"] == 4
    # the held-out layout's opened doors decode to the guesses that opened them, and executing them succeeds
    assert a["success_videos_exact_match"] == {"mean": 1.0, "sem": 0.0, "n": 2}
    assert a["end_to_end_success"]["mean"] == 1.0 and a["failure_videos_still"]["n"] == 2
    calib = load_calibration(tmp_path / "calibration.json")
    assert set(calib) == {"open_door"} and calib["open_door"] == a["calibration"]

    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path}/mlflow.db")
    runs = client.search_runs([client.get_experiment_by_name("door-smoke").experiment_id])
    assert len(runs) == 1 and runs[0].data.metrics["success_videos_exact_match"] == 1.0
