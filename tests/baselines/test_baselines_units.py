"""BC / CQL pieces without the simulator: guess clipping, the observation layout, bad input, params, Table 1."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from ise.baselines.dataset import BaselineDataError, ObservationSpec, action_to_guess, to_mdp_dataset


def test_out_of_range_outputs_are_clipped_to_the_guess_range_and_flagged():
    assert action_to_guess("push_bar", np.array([0.5])) == (0.19, True)
    assert action_to_guess("push_bar", np.array([-0.05], np.float32)) == (pytest.approx(-0.05), False)
    assert action_to_guess("slide_brick", [0.0]) == (0.09, True)
    assert action_to_guess("pick_bar", [np.nan]) == (0.0, True)  # non-finite: the range's middle
    assert action_to_guess("open_box", np.int64(1)) == ("slide", False)
    assert action_to_guess("turn_faucet", 0) == ("open", False)
    assert action_to_guess("open_box", 5) == ("slide", True)


def test_observation_is_frame_pca_then_history_then_flag(tmp_path):
    spec = ObservationSpec("push_bar", "pixels", 8, np.array([1.0, 1.0, 1.0], np.float32),
                           np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 2.0]], np.float32), 3)
    assert spec.size == 6
    assert spec.observation(np.array([2.0, 5.0, 3.0]), None).tolist() == [1.0, 4.0, 0.0, 0.0, 0.0, 0.0]
    assert spec.observation(np.array([1.0, 1.0, 1.0]), np.array([0.6, 0.0, 0.8])).tolist() == \
        pytest.approx([0.0, 0.0, 0.6, 0.0, 0.8, 1.0])
    spec.save(tmp_path / "obs.npz")
    back = ObservationSpec.load(tmp_path / "obs.npz")
    assert (back.task, back.encoder, back.n_frames, back.history_dim) == ("push_bar", "pixels", 8, 3)
    assert np.array_equal(back.frame_components, spec.frame_components)


def test_a_missing_d3rlpy_names_the_install_command(monkeypatch):
    from ise.baselines import require_d3rlpy

    monkeypatch.setitem(sys.modules, "d3rlpy", None)  # what an environment without it gives: ImportError
    with pytest.raises(ImportError, match=r"pip install d3rlpy==2\.8\.0"):
        require_d3rlpy()


def test_an_empty_training_set_names_the_fix():
    empty = {"observations": np.zeros((0, 4), np.float32), "actions": np.zeros((0, 1), np.float32),
             "rewards": np.zeros(0, np.float32), "terminals": np.zeros(0, np.float32)}
    with pytest.raises(BaselineDataError, match="dvc repro collect encode"):
        to_mdp_dataset(empty, "push_bar")


def _write_task(root, task, success):
    """An index and embeddings for ``task`` (2 training objects × 2 attempts) from random 8-frame videos."""
    import pandas as pd

    from ise.data.embeddings import build_task_embeddings, save_embeddings
    from ise.data.index import write_index
    from ise.encoders import make_encoder

    rows = []
    for obj in range(2):
        for a in range(2):
            rows.append({"task": task, "object_id": obj, "attempt": a, "hidden": "lift", "guess": ["slide", "lift"][a],
                         "success": success and a == 1, "length": 10, "seed": obj, "split": "train", "shard": "x.tar",
                         "key": f"{task}_{obj:05d}_{a:02d}", "correct": a == 1, "n_frames": 8})
    write_index(root / "raw" / "index.parquet", rows)
    videos = np.random.default_rng(0).integers(0, 255, (4, 8, 32, 32, 3), dtype=np.uint8)
    enc = make_encoder("pixels")
    emb = build_task_embeddings(pd.DataFrame(rows), enc.encode(videos), 2, enc.distance)
    save_embeddings(root / "emb" / "pixels" / f"{task}.npz", emb)


def test_missing_embeddings_and_no_success_to_imitate_stop_with_the_fix(tmp_path):
    from ise.baselines.train import train_all
    from ise.params import BaselinesParams

    _write_task(tmp_path, "open_box", success=False)
    p = BaselinesParams(algos=["bc"], tasks=["open_box"], n_steps=2, n_steps_per_epoch=1)
    with pytest.raises(BaselineDataError, match="no successful training attempt.*baselines.bc_data: all"):
        train_all(p, tmp_path / "raw", tmp_path / "emb", tmp_path / "out", 8, tracking=False)
    p = BaselinesParams(algos=["bc"], tasks=["open_box", "turn_faucet"])
    with pytest.raises(FileNotFoundError, match=r"turn_faucet.npz are missing: run `dvc repro encode`"):
        train_all(p, tmp_path / "raw", tmp_path / "emb", tmp_path / "out", 8, tracking=False)
    assert not (tmp_path / "out").exists()  # every task's data is checked before any training


def test_a_missing_policy_names_the_stage(tmp_path):
    from ise.baselines.train import load_trained

    with pytest.raises(FileNotFoundError, match="run `dvc repro baselines`"):
        load_trained(tmp_path, "cql", "push_bar")
    with pytest.raises(FileNotFoundError, match="run `make latent` .*latent_baselines.*pearl_ac in latent.variants"):
        load_trained(tmp_path, "pearl_ac", "push_bar")  # the latent-context policies are that pipeline's


def test_baselines_params_validate(tmp_path):
    from ise.params import ParamsError, load_section

    (tmp_path / "p.yaml").write_text("baselines:\n  algos: [bc, dqn]\n  frame_dim: -1\n")
    with pytest.raises(ParamsError, match=r"baselines.algos\[1\].*dqn") as err:
        load_section(tmp_path / "p.yaml", "baselines")
    assert "baselines.frame_dim" in str(err.value)
    p = load_section("params.yaml", "baselines")
    assert p.algos == ["bc", "cql"] and p.bc_data == "success"
    assert {"bc", "cql"} <= set(load_section("params.yaml", "evaluate").variants)
    # the latent-context four run in their own pipeline, which trains the -AC policies its variants need
    latent = load_section("params.yaml", "latent")
    assert latent.algos == ["pearl_ac", "hipmdp_ac"] and latent.n_trials == 30
    assert not set(latent.variants) & set(load_section("params.yaml", "evaluate").variants)
    (tmp_path / "l.yaml").write_text("latent:\n  variants: [pearl_ise]\n")
    assert load_section(tmp_path / "l.yaml", "latent").algos == ["pearl_ac"]  # an -ISE row needs its -AC's latent
    (tmp_path / "l.yaml").write_text("latent:\n  variants: [ours]\n")
    with pytest.raises(ParamsError, match="latent.variants"):
        load_section(tmp_path / "l.yaml", "latent")


def test_the_policy_variants_are_in_the_variant_table_and_run_trial_refuses_them():
    from ise.params import EvaluateParams
    from ise.planning.replanner import run_trial, variant

    assert (variant("bc").n, variant("bc").select) == (1, "policy") and variant("cql", 4).n == 1
    with pytest.raises(ValueError, match="run_policy_trial"):
        run_trial(None, variant("cql"), EvaluateParams(), 0, 0.0)


def test_table1_prints_measured_bc_and_cql_beside_the_papers(tmp_path):
    from ise.constants import TASKS
    from ise.eval import report, tables

    for v, mean in (("bc", 9.0), ("cql", 10.0), ("ours", 3.0)):
        for t in TASKS:
            path = tmp_path / v / f"{t}.json"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps({"variant": v, "task": t, "replans_mean": mean, "replans_sem": 0.5,
                                        "success_rate": 0.5, "n_trials": 4, "unsolved": 2, "max_attempts": 14,
                                        "seconds_per_replan": {"encode": 0.01, "policy": 0.001, "total": 0.011}}))
    variants = ["cql", "bc", "ours"]
    results, missing = report.load_results(tmp_path, variants)
    s = report.summarise(results, missing, variants, "ours", None)
    assert s["table1"]["bc"]["all_normalised"] == pytest.approx(3.0) and s["table1"]["cql"]["paper"]["label"] == "CQL"
    assert "CQL" not in s["paper_only"] and "BC" not in s["paper_only"] and "AVDC" in s["paper_only"]
    md = tables.main_markdown(s).splitlines()
    rows = [line.split(" | ")[0] for line in md if line.startswith("| ")]
    assert rows[2:6] == ["| cql", "| paper: CQL", "| bc", "| paper: BC"]
    assert "| bc | 4 | 9.00 ± 0.50 (50 %) |" in tables.main_markdown(s)
    assert r"paper: BC} & \textit{400} & \textit{10.26 $\pm$ 0.30}" in tables.main_latex(s)
    assert "| bc (5 tasks) | – | – | – | – | – | – | – | 0.010 | 0.001 |" in tables.runtime_markdown(s)
