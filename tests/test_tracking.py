"""ise.tracking against a real sqlite MLflow store in a temporary directory."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from ise import tracking


@dataclass(frozen=True)
class _Cfg:
    n_seeds: int = 2
    tasks: tuple[str, ...] = ("push_bar",)


@pytest.fixture()
def store(tmp_path, monkeypatch):
    uri = f"sqlite:///{tmp_path}/m.db"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    yield uri
    import mlflow

    if mlflow.active_run() is not None:  # a failing test must not leak its run into the next one
        mlflow.end_run()


def test_run_round_trip(store, tmp_path):
    from mlflow.tracking import MlflowClient

    artifact = tmp_path / "summary.json"
    artifact.write_text(json.dumps({"push_bar": {"tolerance": 0.05}}, sort_keys=True))
    params = {"calibrate": _Cfg(), "envs": {"image_size": 64}}
    with tracking.start_run("calibrate", run_name="push_bar", params=params, tags={"stage": "calibrate"}) as run:
        logged = tracking.log_metrics_flat({"push_bar": {"correct_guess_success": 0.95, "n_seeds": 2}, "ok": True})
        tracking.log_metrics_flat({"train/loss": 0.5}, step=3)
        import mlflow

        mlflow.log_artifact(str(artifact))
        run_id = run.info.run_id

    assert logged == {"push_bar/correct_guess_success": 0.95, "push_bar/n_seeds": 2.0, "ok": 1.0}
    client = MlflowClient(tracking_uri=store)
    got = client.get_run(run_id)
    assert got.info.status == "FINISHED"
    assert got.info.run_name == "push_bar"
    assert got.data.params == {"calibrate.n_seeds": "2", "calibrate.tasks": "('push_bar',)", "envs.image_size": "64"}
    assert got.data.metrics == {"push_bar/correct_guess_success": 0.95, "push_bar/n_seeds": 2.0, "ok": 1.0,
                                "train/loss": 0.5}
    assert got.data.tags["stage"] == "calibrate"
    assert [m.step for m in client.get_metric_history(run_id, "train/loss")] == [3]

    experiment = client.get_experiment_by_name("calibrate")
    assert experiment.artifact_location == (tmp_path / "mlartifacts" / "calibrate").as_uri()
    assert [a.path for a in client.list_artifacts(run_id)] == ["summary.json"]
    local = client.download_artifacts(run_id, "summary.json", str(tmp_path / "dl"))
    assert json.loads(Path(local).read_text()) == {"push_bar": {"tolerance": 0.05}}


def test_second_run_reuses_experiment_and_failed_block_marks_run_failed(store):
    from mlflow.tracking import MlflowClient

    with tracking.start_run("exp", run_name="a") as first:
        pass
    with pytest.raises(RuntimeError), tracking.start_run("exp", run_name="b") as second:
        raise RuntimeError("boom")
    client = MlflowClient(tracking_uri=store)
    assert first.info.experiment_id == second.info.experiment_id
    assert client.get_run(second.info.run_id).info.status == "FAILED"


def test_log_metrics_flat_rejects_non_numbers_by_key(store):
    with tracking.start_run("exp"), pytest.raises(TypeError, match=r"'a/b'.*str 'x'"):
        tracking.log_metrics_flat({"a": {"b": "x"}})


def test_tracking_uri_defaults_to_repo_root_db(tmp_path, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    (tmp_path / "params.yaml").write_text("{}\n")
    (tmp_path / "sub" / "deeper").mkdir(parents=True)
    monkeypatch.chdir(tmp_path / "sub" / "deeper")
    root = tmp_path.resolve()
    assert tracking.repo_root() == root
    assert tracking.tracking_uri() == f"sqlite:///{root}/mlflow.db"
    assert tracking.artifact_location("calibrate") == (root / "mlartifacts" / "calibrate").as_uri()
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "http://127.0.0.1:5000")
    assert tracking.tracking_uri() == "http://127.0.0.1:5000"
    assert tracking.artifact_location("calibrate") is None


def test_import_ise_is_cheap():
    code = ("import sys, ise, ise.params, ise.tracking, ise.constants; "
            "print([m for m in ('torch', 'mujoco', 'metaworld', 'mlflow', 'transformers') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_every_experiment_is_tagged_as_model_development(store):
    """MLflow 3 opens an untagged experiment on its GenAI overview; ours open on the runs list."""
    from mlflow.tracking import MlflowClient

    with tracking.start_run("calibrate", run_name="a") as run:
        pass
    client = MlflowClient(tracking_uri=store)
    exp = client.get_experiment(run.info.experiment_id)
    assert exp.tags[tracking.EXPERIMENT_KIND_TAG] == tracking.EXPERIMENT_KIND == "custom_model_development"
    # an experiment made before the tag existed gets it on the next use, and keeps its id
    old = client.create_experiment("old", artifact_location=tracking.artifact_location("old", store))
    assert tracking.EXPERIMENT_KIND_TAG not in client.get_experiment(old).tags
    assert tracking.ensure_experiment("old") == old
    assert client.get_experiment(old).tags[tracking.EXPERIMENT_KIND_TAG] == tracking.EXPERIMENT_KIND
    assert tracking.ensure_experiment("calibrate") == run.info.experiment_id


_KILLED_SCRIPT = """
import time
from ise.tracking import start_run, stop_on_sigterm
stop_on_sigterm()
with start_run("killed", run_name="long stage") as run:
    print(run.info.run_id, flush=True)
    time.sleep(60)
"""


def test_a_stage_stopped_by_sigterm_ends_its_run_killed(store, tmp_path):
    from mlflow.tracking import MlflowClient

    proc = subprocess.Popen([sys.executable, "-c", _KILLED_SCRIPT], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "MLFLOW_TRACKING_URI": store})
    run_id = proc.stdout.readline().strip()  # the run is open
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) != 0  # the interrupt still ends the process with an error status
    run = MlflowClient(tracking_uri=store).get_run(run_id)
    assert run.info.status == "KILLED" and run.info.run_name == "long stage"


def test_runs_url_opens_the_runs_list_not_the_genai_overview(store):
    exp_id = tracking.ensure_experiment("urls")
    assert tracking.runs_url(exp_id) == f"http://127.0.0.1:5000/#/experiments/{exp_id}?workflowType=machine_learning"
    out = subprocess.run([sys.executable, "-m", "ise.tracking"], capture_output=True, text=True, check=True,
                         env={**os.environ, "MLFLOW_TRACKING_URI": store}).stdout
    assert "urls" in out and tracking.runs_url(exp_id) in out
