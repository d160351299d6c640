"""Smoke test: collect then encode, end to end on tiny params, as subprocesses (real shards, real MLflow)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
TASKS = ["push_bar", "pick_bar", "slide_brick", "open_box", "turn_faucet"]

pytestmark = [pytest.mark.slow, pytest.mark.sim]


def _run(args, tmp_path, check=True):
    env = {**os.environ, "MUJOCO_GL": "egl", "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path}/mlflow.db"}
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=env, check=check, timeout=900,
                          capture_output=not check, text=True)


def test_collect_then_encode(tmp_path):
    raw, emb = tmp_path / "raw", tmp_path / "emb"
    _run(["stages/collect.py", "--params", "tests/params_smoke.yaml", "--out", str(raw),
          "--report", str(tmp_path / "collect.json")], tmp_path)
    summary = json.loads((tmp_path / "collect.json").read_text())
    assert summary["episodes"] == 5 * 3 * 2 * 2  # tasks × layouts × θ per layout × attempts
    assert all(t["split_layouts"] == {"train": 1, "val": 1, "test": 1} for t in summary["tasks"].values())
    assert summary["bytes_per_episode"] > 1000 and summary["episodes_per_s"] > 0
    for task in TASKS:
        assert sorted(p.name for p in (raw / task).glob("*.tar")) == [f"{task}-00000.tar", f"{task}-00001.tar"]
    # a second run finds every shard complete and collects nothing
    _run(["stages/collect.py", "--params", "tests/params_smoke.yaml", "--out", str(raw),
          "--report", str(tmp_path / "collect2.json")], tmp_path)
    assert json.loads((tmp_path / "collect2.json").read_text())["episodes_collected"] == 0

    _run(["stages/encode.py", "--params", "tests/params_smoke.yaml", "--raw", str(raw), "--out", str(emb),
          "--report", str(tmp_path / "retrieval.json")], tmp_path)
    report = json.loads((tmp_path / "retrieval.json").read_text())
    assert set(report) == set(TASKS)
    assert {"retrieval_error", "random_error"} <= set(report["push_bar"])
    assert {"exact_match", "random_match"} <= set(report["open_box"])
    with np.load(emb / "pixels" / "push_bar.npz") as z:
        assert z["raw"].shape == (12, 8 * 768) and z["pca"].shape[0] == 12
        assert len(z["object_ids"]) <= 6 and z["canonical"].shape[1] == 8 * 768

    # train on the tiny data; a second run resumes from last.ckpt into the same MLflow run
    models, metrics = tmp_path / "models", tmp_path / "train.json"
    train = ["stages/train.py", "--params", "tests/params_smoke.yaml", "--raw", str(raw), "--embeddings", str(emb),
             "--out", str(models), "--metrics", str(metrics)]
    _run(train, tmp_path)
    m = json.loads(metrics.read_text())
    for key in ("train/loss", "val/loss", "samples_per_s", "plan_psnr_cond", "plan_psnr_null"):
        assert m[key] is not None and np.isfinite(m[key]), key
    assert (models / "video" / "last.ckpt").exists() and (models / "upsampler" / "last.ckpt").exists()
    run_id = (models / "video" / "mlflow_run_id").read_text()
    _run(train, tmp_path)
    assert (models / "video" / "mlflow_run_id").read_text() == run_id
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path}/mlflow.db")
    exp = client.get_experiment_by_name("train-smoke")
    assert len(client.search_runs([exp.experiment_id])) == 1
    assert any(a.path == "samples" for a in client.list_artifacts(run_id.strip()))
    run = client.get_run(run_id.strip())
    assert run.info.status == "FINISHED" and run.info.run_name.startswith("train default: unet3d")

    # train.devices: 2 with strategy: ddp on CPU (gloo, two processes): rank 0 writes the model, metrics and run
    ddp_params, ddp_models, ddp_metrics = tmp_path / "params_ddp.yaml", tmp_path / "models_ddp", tmp_path / "ddp.json"
    ddp_params.write_text((ROOT / "tests/params_smoke.yaml").read_text()
                          .replace("  devices: auto", "  devices: 2").replace("  strategy: auto", "  strategy: ddp")
                          .replace("mlflow_experiment: train-smoke", "mlflow_experiment: train-smoke-ddp"))
    _run(["stages/train.py", "--params", str(ddp_params), "--raw", str(raw), "--embeddings", str(emb),
          "--out", str(ddp_models), "--metrics", str(ddp_metrics)], tmp_path)
    assert json.loads(ddp_metrics.read_text())["steps"] == 6 and (ddp_models / "video" / "last.ckpt").exists()
    (ddp_run,) = client.search_runs([client.get_experiment_by_name("train-smoke-ddp").experiment_id])
    assert ddp_run.info.status == "FINISHED"
    assert ddp_run.info.run_id == (ddp_models / "video" / "mlflow_run_id").read_text().strip()

    # a train stopped by SIGTERM (a kill, DVC on Ctrl-C) ends its MLflow run KILLED, not RUNNING
    long_params, kill_models = tmp_path / "params_long.yaml", tmp_path / "models_kill"
    long_params.write_text((ROOT / "tests/params_smoke.yaml").read_text().replace("  max_steps: 6", "  max_steps: 5000")
                           .replace("mlflow_experiment: train-smoke", "mlflow_experiment: train-smoke-kill"))
    env = {**os.environ, "MUJOCO_GL": "egl", "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path}/mlflow.db"}
    proc = subprocess.Popen([sys.executable, "stages/train.py", "--params", str(long_params), "--raw", str(raw),
                             "--embeddings", str(emb), "--out", str(kill_models), "--metrics", str(tmp_path / "k.json")],
                            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while not (kill_models / "video" / "last.ckpt").exists():  # training is under way (first checkpoint: step 2)
        assert proc.poll() is None and time.monotonic() < deadline, "the long train run did not start"
        time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=120) != 0
    killed = client.get_run((kill_models / "video" / "mlflow_run_id").read_text().strip())
    assert killed.info.status == "KILLED"

    # a corrupt checkpoint is named with its fix, as a missing one is
    bad = tmp_path / "models_bad"
    shutil.copytree(models, bad)
    (bad / "video" / "last.ckpt").write_bytes(np.random.default_rng(0).bytes(1000))
    res = _run(["stages/conditioning.py", "--params", "tests/params_smoke.yaml", "--models", str(bad), "--embeddings",
                str(emb), "--raw", str(raw), "--train-metrics", str(metrics), "--out", str(tmp_path / "c_bad")],
               tmp_path, check=False)
    assert res.returncode != 0 and "last.ckpt is unreadable" in res.stderr and "dvc repro train" in res.stderr

    # the conditioning measurement on the tiny model: fresh layouts, three embeddings, executed
    cond = tmp_path / "conditioning"
    _run(["stages/conditioning.py", "--params", "tests/params_smoke.yaml", "--models", str(models), "--embeddings",
          str(emb), "--raw", str(raw), "--train-metrics", str(metrics), "--out", str(cond)], tmp_path)
    summary = json.loads((cond / "summary.json").read_text())["tasks"]
    assert set(summary) == {"open_box", "push_bar"}
    for task, s in summary.items():
        assert s["n_objects"] == 2 and s["null"]["n"] == 2 and s["cross"]["n"] == 2
        assert 0 <= s["cross"]["success"] <= 1 and s["val"] is not None and "gap_cross" in s["val"]
    records = [json.loads(line) for line in (cond / "records.jsonl").read_text().splitlines()]
    assert len(records) == 4 and all(r["seed"] >= 300_000 for r in records)
    # evaluate.layout_distance: object (the smoke params): the cross object is the nearest by object mask
    assert json.loads((cond / "summary.json").read_text())["layout_distance"] == "object"
    exp = client.get_experiment_by_name("conditioning-smoke")
    assert len(client.search_runs([exp.experiment_id])) == 1

    # closed-loop evaluation on the tiny model, then a rerun that finds every trial done
    ev = ["stages/evaluate.py", "--params", "tests/params_smoke.yaml", "--models", str(models), "--embeddings",
          str(emb), "--raw", str(raw), "--state", str(tmp_path / "eval_state"), "--out", str(tmp_path / "eval")]
    _run(ev, tmp_path)
    trials = {"avdc": 2, "ours": 3, "ours_refine": 2}  # evaluate.n_trials 2, n_trials_by_variant {ours: 3}
    for variant in ("avdc", "ours", "ours_refine"):
        for task in ("open_box", "push_bar"):
            r = json.loads((tmp_path / "eval" / variant / f"{task}.json").read_text())
            assert r["n_trials"] == trials[variant] and 0 <= r["replans_mean"] <= 1 and len(r["success_within_k"]) == 2
            assert r["seeds"] == list(range(200000, 200000 + trials[variant]))
            assert r["seconds_per_replan"]["sampler"] > 0 and r["seconds_per_replan"]["execute"] > 0
            assert r["time_to_success_mean"] >= 25.0 * (1 - r["success_rate"])
    (setting,) = (tmp_path / "eval_state").iterdir()
    lines = (setting / "ours" / "push_bar.jsonl").read_text().splitlines()
    assert len(lines) == 3
    exp = client.get_experiment_by_name("evaluate-smoke")
    runs = client.search_runs([exp.experiment_id])
    parents = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    assert len(parents) == 6 and len(runs) == 6 + 2 * sum(trials.values())
    curve = client.get_metric_history(parents[0].info.run_id, "success_within_k")
    assert [m.step for m in sorted(curve, key=lambda m: m.step)] == [0, 1]
    for name in ("encode-smoke", "train-smoke", "evaluate-smoke"):  # every experiment opens on its runs list
        assert client.get_experiment_by_name(name).tags["mlflow.experimentKind"] == "custom_model_development"
    child = next(r for r in runs if r.info.run_name == "ours/push_bar/trial000")
    assert any(a.path == "gifs" for a in client.list_artifacts(child.info.run_id))
    _run(ev, tmp_path)  # resumes: nothing left to run, no trial repeated
    assert (setting / "ours" / "push_bar.jsonl").read_text().splitlines() == lines
    assert len(client.search_runs([exp.experiment_id])) == len(runs)

    # the Ray backend (a local instance of evaluate.workers = 2 CPUs) runs the same trials to the same results
    ray_params = tmp_path / "params_ray.yaml"
    ray_params.write_text((ROOT / "tests/params_smoke.yaml").read_text()
                          .replace("  backend: local", "  backend: ray")
                          .replace("mlflow_experiment: evaluate-smoke", "mlflow_experiment: evaluate-smoke-ray"))
    _run(["stages/evaluate.py", "--params", str(ray_params), "--models", str(models), "--embeddings", str(emb),
          "--raw", str(raw), "--state", str(tmp_path / "eval_state_ray"), "--out", str(tmp_path / "eval_ray")], tmp_path)
    (ray_setting,) = (tmp_path / "eval_state_ray").iterdir()
    assert ray_setting.name == setting.name  # the backend is not a setting that changes results
    keys = ("guess", "success", "picked", "n_candidates", "retrieved_hidden")
    for variant in ("avdc", "ours", "ours_refine"):
        for task in ("open_box", "push_bar"):
            def outcomes(d):
                ts = sorted((json.loads(x) for x in (d / variant / f"{task}.jsonl").read_text().splitlines()),
                            key=lambda t: t["trial"])
                return [(t["trial"], t["seed"], t["replans"], [[a.get(k) for k in keys] for a in t["attempts"]])
                        for t in ts]
            assert outcomes(ray_setting) == outcomes(setting), (variant, task)
    ray_exp = client.get_experiment_by_name("evaluate-smoke-ray")
    assert len(client.search_runs([ray_exp.experiment_id])) == len(runs)

    # sweep points (stages/sweep.py, as DVC runs sweep_<axis>@<point>): the default point copies evaluate's trials
    sweeps = tmp_path / "sweeps"

    def sweep(axis, point, params="tests/params_smoke.yaml", out=sweeps):
        _run(["stages/sweep.py", "--params", str(params), "--axis", axis, "--point", point, "--models", str(models),
              "--embeddings", str(emb), "--raw", str(raw), "--eval-state", str(tmp_path / "eval_state"),
              "--state", str(tmp_path / "sweep_state" / axis / point), "--out", str(out / axis / point)], tmp_path)
        return json.loads((out / axis / point / "summary.json").read_text())

    default = sweep("n_candidates", "2")
    assert default["default"] and default["reused_trials"] == 2 * 2 and default["status"] == "ok"
    for task in ("open_box", "push_bar"):
        ours = json.loads((tmp_path / "eval" / "ours" / f"{task}.json").read_text())
        assert default["results"][task]["replans"] == ours["replans"][:2]
    one = sweep("n_candidates", "1")
    assert not one["default"] and one["reused_trials"] == 0 and one["results"]["push_bar"]["n_trials"] == 2
    (one_state,) = (tmp_path / "sweep_state" / "n_candidates" / "1").iterdir()
    attempts = [a for line in (one_state / "ours" / "push_bar.jsonl").read_text().splitlines()
                for a in json.loads(line)["attempts"]]
    assert {a["n_candidates"] for a in attempts} == {1}
    assert sweep("distance", "masked_l2")["status"] == "ok"
    absent = sweep("distance", "dinov2", out=tmp_path / "sweeps_no_weights")  # no DINOv2 weights here
    assert absent["status"] == "weights not present" and "hf download" in absent["detail"] and not absent["results"]
    assert "evaluate.reject_weights" in absent["detail"]
    assert (tmp_path / "sweep_state" / "distance" / "dinov2" / "status.json").exists()  # DVC needs the output
    from transformers import Dinov2Config, Dinov2Model

    Dinov2Model(Dinov2Config(patch_size=14, hidden_size=32, intermediate_size=64, num_hidden_layers=1,
                             num_attention_heads=2, image_size=224)).save_pretrained(tmp_path / "dinov2-tiny")
    tiny = tmp_path / "params_dinov2.yaml"
    tiny.write_text((ROOT / "tests/params_smoke.yaml").read_text().replace(
        "  reject_kernel: l2\n", f"  reject_kernel: l2\n  reject_weights: {tmp_path / 'dinov2-tiny'}\n", 1))
    ran = sweep("distance", "dinov2", params=tiny)  # reject_kernel: dinov2 with tiny local weights runs its trials
    assert ran["status"] == "ok" and ran["results"]["open_box"]["n_trials"] == 2
    sweep_exp = client.get_experiment_by_name("sweeps-smoke").experiment_id
    tagged = client.search_runs([sweep_exp], "tags.sweep = 'n_candidates'")
    assert {r.data.tags["point"] for r in tagged} == {"1", "2"} and all(r.info.status == "FINISHED" for r in tagged)

    # replanning on an unseen appearance (experiments/appearance/dvc.yaml): Table 1's first trials with the task
    # object recoloured, paired by seed with the evaluate stage's default-appearance trials
    def appearance_replans(seen=tmp_path / "eval", check=True):
        return _run(["stages/appearance_replans.py", "--params", "tests/params_smoke.yaml", "--models", str(models),
                     "--embeddings", str(emb), "--raw", str(raw), "--seen", str(seen), "--state",
                     str(tmp_path / "appearance_state"), "--out", str(tmp_path / "appearance_replans")], tmp_path, check)

    refused = appearance_replans(seen=tmp_path / "no_eval", check=False)  # nothing to pair with: refused first
    assert refused.returncode != 0 and "Run the evaluate stage first" in refused.stderr
    assert not (tmp_path / "appearance_state").exists()
    appearance_replans()
    ar = json.loads((tmp_path / "appearance_replans" / "summary.json").read_text())
    (ar_state,) = (tmp_path / "appearance_state").iterdir()
    assert json.loads((ar_state / "params.json").read_text())["appearance"] == "randomized"
    for task in ("open_box", "push_bar"):
        for name in ("ours", "avdc"):
            seen = json.loads((tmp_path / "eval" / name / f"{task}.json").read_text())
            unseen = json.loads((tmp_path / "appearance_replans" / "eval" / name / f"{task}.json").read_text())
            assert unseen["seeds"] == seen["seeds"][:2] and ar[name]["seen"][task]["n_trials"] == 2
            d = ar[name]["unseen_minus_seen"][task]
            assert d["n"] == 2 and d["mean"] == pytest.approx(np.mean(unseen["replans"]) - np.mean(seen["replans"][:2]))
        assert ar["avdc_minus_ours"]["unseen"][task]["n"] == 2
    appearance_replans()  # resumed: every trial is found finished, the summary is the same
    assert json.loads((tmp_path / "appearance_replans" / "summary.json").read_text()) == ar
    ar_runs = client.search_runs([client.get_experiment_by_name("appearance_replans-smoke").experiment_id],
                                 "tags.sweep = 'appearance'")
    assert ar_runs and {r.data.tags["point"] for r in ar_runs} == {"randomized"}

    # noisy backgrounds by rejection distance (experiments/noisy/dvc.yaml): one row per distance on the same
    # noisy scenes, sharing attempt 0 through the memo; dinov2 without weights runs nothing and says so
    _run(["stages/noisy_backgrounds.py", "--params", "tests/params_smoke.yaml", "--models", str(models),
          "--embeddings", str(emb), "--raw", str(raw), "--memo", str(tmp_path / "noisy_memo"), "--state",
          str(tmp_path / "noisy_state"), "--out", str(tmp_path / "noisy")], tmp_path)
    nb = json.loads((tmp_path / "noisy" / "summary.json").read_text())
    assert set(nb["table"]) == {"none", "l2", "masked_l2", "avdc"} and "hf download" in nb["not_run"]["dinov2"]
    assert all(nb["table"][row]["open_box"]["n_trials"] == 2 for row in nb["table"])
    assert set(nb["masking"]) == {"masked_l2 − l2"} and nb["masking"]["masked_l2 − l2"]["open_box"]["n"] == 2
    settings = [json.loads((d / "params.json").read_text()) for d in (tmp_path / "noisy_state").iterdir()]
    # none (ours_no_rejection), l2 (ours) and avdc differ only by variant: one setting; masked_l2 its own
    assert {s["background"] for s in settings} == {"pixel_noise"} and len(settings) == 2
    assert {s["reject_kernel"] for s in settings} == {"l2", "masked_l2"}
    masked = json.loads((tmp_path / "noisy" / "masked_l2" / "ours" / "open_box.json").read_text())
    assert masked["memo_hits"]["plan"] > 0  # attempt 0's candidates were made by the l2 row
    nb_runs = client.search_runs([client.get_experiment_by_name("noisy_backgrounds-smoke").experiment_id],
                                 "tags.sweep = 'noisy_backgrounds'")
    assert {r.data.tags["point"] for r in nb_runs} == {"none", "l2", "masked_l2", "avdc"}

    # the data-scale pipeline (experiments/data_scale/dvc.yaml) on the tiny data: subset, encode, train (the
    # root stages' scripts on the subset; its baselines likewise, tested above), then its evaluation
    ds = tmp_path / "data_scale"
    # two tasks and PCA 2: the tiny subset has too few training videos per task for the smoke PCA's 4
    ds_params = tmp_path / "params_data_scale.yaml"
    cfg = yaml.safe_load((ROOT / "tests/params_smoke.yaml").read_text())
    cfg["encode"].update(pca_dim=2, tasks=["push_bar", "open_box"])
    cfg["train"]["tasks"] = ["push_bar", "open_box"]
    ds_params.write_text(yaml.safe_dump(cfg))
    _run(["stages/subset.py", "--params", "tests/params_smoke.yaml", "--raw", str(raw), "--out", str(ds / "raw"),
          "--report", str(ds / "reports" / "subset.json")], tmp_path)
    info = json.loads((ds / "reports" / "subset.json").read_text())
    assert info["subset"]["open_box"] == info["full"]["open_box"]  # box and faucet keep every failure
    assert info["subset"]["push_bar"]["successes"] == info["full"]["push_bar"]["successes"]
    assert info["failure_fraction"]["push_bar"] == 1 / 6
    assert info["subset"]["push_bar"]["failures"] == round(info["full"]["push_bar"]["failures"] * (1000 / 6000))
    _run(["stages/encode.py", "--params", str(ds_params), "--raw", str(ds / "raw"), "--out",
          str(ds / "embeddings"), "--report", str(ds / "reports" / "encode.json")], tmp_path)
    _run(["stages/train.py", "--params", str(ds_params), "--raw", str(ds / "raw"), "--embeddings",
          str(ds / "embeddings"), "--out", str(ds / "models"), "--metrics", str(ds / "reports" / "train.json")], tmp_path)
    _run(["stages/data_scale.py", "--params", str(ds_params), "--models", str(ds / "models"), "--embeddings",
          str(ds / "embeddings"), "--raw", str(ds / "raw"), "--state", str(ds / "state"),
          "--out", str(ds / "reports" / "eval")], tmp_path)
    assert json.loads((ds / "reports" / "eval" / "ours" / "push_bar.json").read_text())["n_trials"] == 2
    ds_runs = client.search_runs([client.get_experiment_by_name("data_scale-smoke").experiment_id],
                                 "tags.sweep = 'data_scale'")
    assert ds_runs and {r.data.tags["point"] for r in ds_runs} == {"28%"}

    _run(["stages/report.py", "--params", "tests/params_smoke.yaml", "--eval", str(tmp_path / "eval"),
          "--calibration", "reports/calibration/summary.json", "--conditioning", str(cond / "summary.json"),
          "--sweeps", str(sweeps), "--data-scale", str(ds / "reports"), "--figures", str(tmp_path / "figures"),
          "--appearance-replans", str(tmp_path / "appearance_replans" / "summary.json"),
          "--noisy-backgrounds", str(tmp_path / "noisy" / "summary.json"),
          "--out", str(tmp_path / "tables")], tmp_path)
    abl = json.loads((tmp_path / "tables" / "ablations.json").read_text())
    # decoded with the evaluate stage's calibration: nothing stale
    assert json.loads((tmp_path / "tables" / "appendix.json").read_text())["appearance_replans"] == {**ar, "stale": []}
    assert "## Replanning on an unseen object appearance" in (tmp_path / "tables" / "appendix.md").read_text()
    appendix = json.loads((tmp_path / "tables" / "appendix.json").read_text())
    assert appendix["noisy_backgrounds"]["masked_l2"]["open_box"]["n_trials"] == 2
    assert appendix["noisy_backgrounds_claims"]["not_run"]["dinov2"] == nb["not_run"]["dinov2"]
    scale = abl["data_scale"]["points"]
    assert scale["ours 28%"]["status"] == "ok" and scale["ours 28%"]["against"] == "ours 100%"
    assert scale["ours 28%"]["push_bar"]["n_trials"] == 2 and "vs_against" in scale["ours 28%"]["push_bar"]
    assert abl["data_scale"]["default"] == "ours 100%" and scale["avdc 28%"]["status"] == "ok"
    assert abl["n_candidates"]["default"] == "2"
    positive = all(default["results"][t]["replans_mean"] > 0 for t in ("open_box", "push_bar"))
    assert abl["n_candidates"]["points"]["2"]["normalised"] == (1.0 if positive else None)  # undefined over a 0 mean
    assert abl["n_candidates"]["points"]["1"]["open_box"]["n_trials"] == 2
    assert abl["distance"]["points"]["dinov2"]["status"] == "ok" and (tmp_path / "figures" / "ablations.png").exists()
    assert "## n_candidates (evaluate.n_candidates)" in (tmp_path / "tables" / "ablations.md").read_text()
    # the smoke collection is not what the committed action calibration was fitted on, and Table 1 says so
    assert "Action calibration not fitted on this collection" in (tmp_path / "tables" / "main.md").read_text()
    table = (tmp_path / "tables" / "main.md").read_text()
    assert "ours" in table and (tmp_path / "tables" / "success_within_k.png").exists()
    cond_table = (tmp_path / "tables" / "conditioning.md").read_text()
    assert "| push_bar | 2 | null |" in cond_table and "| open_box | 2 | null |" in cond_table
    assert "| avdc − ours (paired) | 2 |" in table  # over the 2 trials both ran

    # a corrupt shard: encode fails naming the shard and the command that regenerates it
    shard = raw / "open_box" / "open_box-00001.tar"
    shard.write_bytes(shard.read_bytes()[:500])
    proc = _run(["stages/encode.py", "--params", "tests/params_smoke.yaml", "--raw", str(raw), "--out", str(emb),
                 "--report", str(tmp_path / "r2.json")], tmp_path, check=False)
    assert proc.returncode != 0 and "open_box-00001.tar" in proc.stderr and "dvc repro collect" in proc.stderr
