"""The train stage's orchestration (ise/train.py) on a real MLflow store: resuming a run whose params
changed keeps the run and says so; a model trained with other model params or on other data is set
aside, not resumed; the video module is built from the train params by name."""

from __future__ import annotations

import logging
from pathlib import Path

from mlflow.tracking import MlflowClient

from ise.constants import MLFLOW_URI_ENV, TASKS
from ise.models.presets import resolve_train_params
from ise.params import load_section
from ise.train import _set_aside_if_incompatible, data_fingerprint, mlflow_logger, upsampler_precision, video_module

ROOT = Path(__file__).resolve().parents[1]


def _params():
    return resolve_train_params(load_section(ROOT / "tests" / "params_smoke.yaml", "train"))


def test_a_resumed_run_with_changed_params_keeps_its_run_and_is_tagged(tmp_path, monkeypatch, caplog):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    monkeypatch.setenv(MLFLOW_URI_ENV, uri)
    p = _params()
    run_file = tmp_path / "video" / "mlflow_run_id"
    first = mlflow_logger(p, run_file, n_params=10, precision="32-true")
    assert run_file.read_text().strip() == first.run_id
    client = MlflowClient(tracking_uri=uri)
    assert client.get_run(first.run_id).data.params["train/max_steps"] == str(p.max_steps)

    with caplog.at_level(logging.WARNING, logger="ise.train"):
        again = mlflow_logger(p.model_copy(update={"max_steps": p.max_steps + 5}), run_file, 10, "32-true")
    assert again.run_id == first.run_id
    run = client.get_run(first.run_id)
    assert run.data.tags["resumed_with_changed_params"] == "true"
    assert run.data.params["train/max_steps"] == str(p.max_steps)  # MLflow params are immutable
    assert "changed params" in caplog.text


def test_the_module_takes_the_params_by_name():
    p = _params().model_copy(update={"guide": False})  # no guide: no embeddings to read
    m = video_module(p, state_dim=7, emb_dir=Path("unused"))
    h = m.hparams
    assert (h.lr, h.ema_decay, h.p_drop_state, h.p_drop_mode, h.num_timesteps, h.sampling_steps) == (
        p.lr, p.ema_decay, p.p_drop_state, p.p_drop_mode, p.num_timesteps, p.sampling_steps)
    assert (h.min_snr_gamma, h.guidance_scale, h.p_plan, h.state_lr_mult, h.snr_floor) == (
        p.min_snr_gamma, p.guidance_scale, p.p_plan, p.state_lr_mult, p.snr_floor)
    assert h.unet["n_tasks"] == len(TASKS) and h.unet["state_dim"] == 7
    assert h.data == {"state": p.state, "encoder": p.encoder, "resolution": p.resolution, "tasks": list(p.tasks)}


def test_an_extra_task_gets_its_own_token_and_its_source_joins_the_data_record(tmp_path):
    from ise.constants import task_index
    from ise.data.datamodule import Source
    from ise.train import n_task_tokens

    assert n_task_tokens(list(TASKS)) == n_task_tokens(["push_bar"]) == 5  # the default model's shape, any subset
    assert n_task_tokens([*TASKS, "open_door"]) == task_index("open_door") + 1 == 7
    p = _params().model_copy(update={"guide": False, "tasks": [*TASKS, "open_door"]})
    assert video_module(p, state_dim=7, emb_dir=Path("unused")).hparams.unet["n_tasks"] == 7
    raw, emb, door = tmp_path / "raw", tmp_path / "emb", tmp_path / "door"
    for d in (raw, emb, door / "raw", door / "emb"):
        d.mkdir(parents=True)
    (raw / "index.parquet").write_bytes(b"suite")
    (emb / "push_bar.npz").write_bytes(b"suite embeddings")
    (door / "raw" / "index.parquet").write_bytes(b"door")
    (door / "emb" / "open_door.npz").write_bytes(b"door embeddings")
    alone = data_fingerprint(raw, emb, ["push_bar"])
    joint = data_fingerprint(raw, emb, ["push_bar"], (Source(door / "raw", door / "emb", ("open_door",)),))
    assert {k: joint[k] for k in alone} == alone  # the suite's entries as the default model records them
    assert set(joint) - set(alone) == {f"{door / 'raw'}/index", f"{door / 'raw'}/embeddings/open_door"}


def test_the_upsampler_trains_in_fp32_where_cpu_bf16_would_abort():
    assert upsampler_precision("bf16-mixed", "cpu") == "32-true"
    assert upsampler_precision("32-true", "cpu") == "32-true"


def test_a_model_trained_on_other_data_or_params_is_set_aside_not_resumed(tmp_path, caplog):
    raw, emb = tmp_path / "raw", tmp_path / "emb"
    raw.mkdir(), emb.mkdir()
    (raw / "index.parquet").write_bytes(b"index v1")
    (emb / "push_bar.npz").write_bytes(b"embeddings v1")
    data = data_fingerprint(raw, emb, ["push_bar"])
    assert set(data) == {"index", "embeddings/push_bar"}
    p, video = _params(), tmp_path / "models" / "video"

    def written(step: str) -> None:
        (video / "last.ckpt").write_text(step)

    _set_aside_if_incompatible(p, video, data)  # first run: nothing to set aside
    written("1500")
    _set_aside_if_incompatible(p.model_copy(update={"max_steps": p.max_steps + 5}), video, data)
    assert (video / "last.ckpt").read_text() == "1500"  # same model and data: resumed (schedule may change)

    (raw / "index.parquet").write_bytes(b"index v2")  # e.g. collect re-ran with more layouts
    new = data_fingerprint(raw, emb, ["push_bar"])
    assert new["index"] != data["index"] and new["embeddings/push_bar"] == data["embeddings/push_bar"]
    with caplog.at_level(logging.WARNING, logger="ise.train"):
        _set_aside_if_incompatible(p, video, new)
    assert "training data" in caplog.text
    assert not (video / "last.ckpt").exists() and (video.parent / "video.prev-1" / "last.ckpt").read_text() == "1500"

    written("300")
    _set_aside_if_incompatible(p.model_copy(update={"p_cross": 0.25}), video, new)  # another model
    assert (video.parent / "video.prev-2" / "last.ckpt").read_text() == "300"

    written("600")
    (video / "data.json").unlink()  # written before the data was recorded: cannot be shown to match
    _set_aside_if_incompatible(p.model_copy(update={"p_cross": 0.25}), video, new)
    assert (video.parent / "video.prev-3" / "last.ckpt").read_text() == "600"
