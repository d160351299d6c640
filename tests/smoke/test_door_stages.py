"""The push-or-pull door's pipeline (issue 24 part 2): every stage of experiments/door/dvc.yaml on two real
layouts (8 episodes), as subprocesses with a real MLflow store: collection and the Action Module's fit, then
the embeddings, the joint model beside a tiny suite collection, and replanning after an initial failure."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ise.action import load_calibration
from ise.data.index import read_index

ROOT = Path(__file__).resolve().parents[2]
TASKS = ["push_bar", "open_box"]  # tests/conftest.py's tiny_data


def _run(args: list[str], env: dict, **kw):
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=env, check=True, timeout=900, capture_output=True,
                          text=True, **kw)


@pytest.fixture(scope="module")
def door(smoke_params, tmp_path_factory):
    d = tmp_path_factory.mktemp("door")
    params = smoke_params(d / "params.yaml", train={"tasks": TASKS},
                          door={"n_trials": 2, "min_initial_failures": 2, "max_trials": 4, "n_candidates": 2})
    env = {**os.environ, "MUJOCO_GL": "egl", "MLFLOW_TRACKING_URI": f"sqlite:///{d}/mlflow.db"}
    collect = ["stages/door_collect.py", "--params", str(params), "--out", str(d / "raw"),
               "--report", str(d / "collect.json")]
    _run(collect, env)
    again = _run(collect, env)
    action = ["stages/door_action.py", "--params", str(params), "--raw", str(d / "raw"),
              "--calibration", str(d / "calibration.json"), "--report", str(d / "action.json")]
    _run(action, env)
    return {"dir": d, "params": params, "env": env, "raw": d / "raw", "again": again}


@pytest.mark.slow
@pytest.mark.sim
def test_the_door_is_collected_resumed_and_its_decoder_fitted_and_measured(door):
    d = door["dir"]
    report = json.loads((d / "collect.json").read_text())
    # one training and one held-out layout x 2 modes x (the other mode's guess, its own): physics decides
    for split in ("train", "test"):
        assert report[split]["videos"] == 4 and report[split]["successes"] == 2 and report[split]["layouts"] == 1
        assert report[split]["correct_attempt_success"] == 1.0 and report[split]["wrong_attempt_success"] == 0.0
    index = read_index(door["raw"] / "index.parquet")
    assert set(index["task"]) == {"open_door"} and index["seed"].min() >= 60_000  # ALL_TASKS index 6
    assert "0 to collect" in door["again"].stderr

    a = json.loads((d / "action.json").read_text())
    assert a["n_train_videos"] == 4 and a["n_test_videos"] == 4
    # the held-out layout's opened doors decode to the guesses that opened them, and executing them succeeds
    assert a["success_videos_exact_match"] == {"mean": 1.0, "sem": 0.0, "n": 2}
    assert a["end_to_end_success"]["mean"] == 1.0 and a["failure_videos_still"]["n"] == 2
    calib = load_calibration(d / "calibration.json")
    assert set(calib) == {"open_door"} and calib["open_door"] == a["calibration"]

    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{d}/mlflow.db")
    runs = client.search_runs([client.get_experiment_by_name("door-smoke").experiment_id],
                              filter_string="attributes.run_name = 'door: Action Module fit and held-out decoding'")
    assert len(runs) == 1 and runs[0].data.metrics["success_videos_exact_match"] == 1.0


@pytest.mark.slow
@pytest.mark.sim
def test_the_joint_model_trains_on_both_sources_and_replans_the_door_after_an_initial_failure(door, tiny_data):
    import torch

    from ise.constants import task_index
    from ise.data.embeddings import load_embeddings

    d, env, params = door["dir"], door["env"], door["params"]
    _run(["stages/door_encode.py", "--params", str(params), "--raw", str(door["raw"]), "--out", str(d / "emb"),
          "--report", str(d / "retrieval.json")], env)
    emb = load_embeddings(d / "emb" / "pixels" / "open_door.npz")
    suite = load_embeddings(tiny_data["emb"] / "pixels" / "push_bar.npz")
    assert emb["canonical_pca"].shape[1] == suite["canonical_pca"].shape[1]  # one state size for the joint model
    assert json.loads((d / "retrieval.json").read_text())["open_door"]["n_queries"] == 2  # the held-out failures

    _run(["stages/door_train.py", "--params", str(params), "--raw", str(tiny_data["raw"]),
          "--embeddings", str(tiny_data["emb"]), "--door-raw", str(door["raw"]), "--door-embeddings", str(d / "emb"),
          "--out", str(d / "models"), "--metrics", str(d / "train.json")], env)
    m = json.loads((d / "train.json").read_text())
    assert m["steps"] == 6 and set(m["plan_quality"]["per_task"]) == {*TASKS, "open_door"}
    ckpt = torch.load(d / "models" / "video" / "last.ckpt", map_location="cpu", weights_only=False)
    hp = ckpt["hyper_parameters"]
    assert hp["data"]["tasks"] == [*TASKS, "open_door"] and hp["unet"]["n_tasks"] == task_index("open_door") + 1
    saved = json.loads((d / "models" / "video" / "params.json").read_text())
    assert saved["task_shares"] == {"open_door": 0.4} and saved["mlflow_experiment"] == "door-smoke"
    data = json.loads((d / "models" / "video" / "data.json").read_text())
    assert f"{door['raw']}/index" in data  # the door's index is part of what the model was trained on

    run = _run(["stages/door_eval.py", "--params", str(params), "--models", str(d / "models"),
                "--embeddings", str(d / "emb"), "--raw", str(door["raw"]), "--calibration", str(d / "calibration.json"),
                "--state", str(d / "state"), "--out", str(d / "eval"), "--summary", str(d / "summary.json")], env)
    s = json.loads((d / "summary.json").read_text())
    ours, avdc = (json.loads((d / "eval" / v / "open_door.json").read_text()) for v in ("ours", "avdc"))
    n = s["n_scenes"]
    assert 2 <= n <= 4 and ours["seeds"] == avdc["seeds"] == list(range(700_000, 700_000 + n))
    # trials were added until 2 scenes failed at attempt 0, or the 4 allowed ran
    failed = [i for i, r in enumerate(ours["replans"]) if r == 1]
    assert s["n_initial_failures"] == len(failed) and (len(failed) >= 2 or n == 4)
    if n > 2:  # extended only because the first round had fewer than 2 initial failures
        assert sum(r == 1 for r in ours["replans"][:2]) < 2
    for method, v in (("ours", ours), ("naive", avdc)):
        row = s["methods"][method]
        assert row["n"] == len(failed)
        if failed:
            assert row["success"] == pytest.approx(np.mean([v["solved"][i] for i in failed]))
    assert ours["n_candidates"] == 2 and avdc["n_candidates"] == 1 and s["first_frame_noise"] == 0.1
    assert s["paper"]["ours"]["success"] == 0.75 and s["random_reference"] == 0.5
    assert "success after an initial failure" in run.stderr

    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{d}/mlflow.db")
    exp = client.get_experiment_by_name("door-smoke").experiment_id
    trials = client.search_runs([exp], filter_string="tags.sweep = 'door' and tags.variant = 'ours'")
    gifs = [r for r in trials if r.info.run_name.endswith("trial000")]
    assert len(gifs) == 1 and client.list_artifacts(gifs[0].info.run_id, "gifs")
    assert client.search_runs([exp], filter_string="attributes.run_name LIKE 'train %'")  # the joint model's run
