"""BC / CQL on a tiny real collection: the dataset conversion against the index, a tiny d3rlpy training run
per algorithm (continuous and two-mode), resuming, and a trial of each variant in the real MuJoCo scene."""

from __future__ import annotations


import numpy as np
import pytest

from ise.baselines.dataset import build_transitions, first_frame_features, fit_observation_spec, task_rows, to_mdp_dataset
from ise.envs.spec import get_spec
from ise.params import BaselinesParams, EvaluateParams

pytestmark = pytest.mark.sim
TASKS = ("push_bar", "open_box")
F = 8  # encode.n_frames of the smoke params
TINY = BaselinesParams(algos=["bc", "cql"], tasks=list(TASKS), frame_dim=2, n_steps=20, n_steps_per_epoch=10, batch_size=8, hidden_units=[16])


def _task(tiny_data, task):
    from ise.data.embeddings import load_embeddings
    from ise.data.index import read_index

    emb = load_embeddings(tiny_data["emb"] / "pixels" / f"{task}.npz")
    return emb, task_rows(read_index(tiny_data["raw"] / "index.parquet"), emb, task)


@pytest.mark.parametrize("task", TASKS)
def test_observations_actions_rewards_line_up_with_the_index(tiny_data, task):
    emb, rows = _task(tiny_data, task)
    spec = fit_observation_spec(task, "pixels", rows, emb, F, 2)
    tr = build_transitions(rows, emb, spec)
    train = rows[rows["split"] == "train"]
    assert 0 < len(train) < len(rows)  # val / test objects are left out
    assert list(tr["keys"]) == list(train["key"]) and np.array_equal(tr["attempt"], train["attempt"])
    assert np.array_equal(tr["rewards"], train["success"].to_numpy(np.float32))
    assert np.array_equal(tr["terminals"], np.ones(len(train), np.float32))
    if get_spec(task).continuous:
        assert tr["actions"].shape == (len(train), 1) and np.allclose(tr["actions"][:, 0], train["guess_value"])
    else:
        assert tr["actions"].tolist() == [get_spec(task).modes.index(g) for g in train["guess"]]
    frames, k = first_frame_features(emb["raw"], F), emb["pca"].shape[1]
    assert frames.shape[1] * F == emb["raw"].shape[1]
    d = spec.frame_components.shape[0]  # at most layouts - 1 (test_the_first_frame_pca_spans_only_the_training_layouts)
    assert tr["observations"].shape[1] == d + k + 1
    for i, (pos, row) in enumerate(train.iterrows()):
        f, h, m = tr["observations"][i, :d], tr["observations"][i, d:d + k], tr["observations"][i, -1]
        assert np.allclose(f, (frames[pos] - spec.frame_mean) @ spec.frame_components.T, atol=1e-5)
        before = train[(train["object_id"] == row["object_id"]) & (train["attempt"] < row["attempt"]) & ~train["success"]]
        if before.empty:
            assert m == 0 and not h.any()
        else:  # the latest failed interaction's PCA feature, as the npz holds it
            assert m == 1 and np.allclose(h, emb["pca"][before.index[-1]])
    first = train.groupby("object_id").head(1).index
    assert all(not tr["observations"][list(train.index).index(p), -1] for p in first)  # attempt 0: null history

    import d3rlpy

    ds = to_mdp_dataset(tr, task)
    assert ds.transition_count == len(train) and len(ds.episodes) == len(train)
    assert all(ep.size() == 1 and ep.terminated for ep in ds.episodes)
    assert np.allclose(ds.episodes[1].observations[0], tr["observations"][1])
    assert float(ds.episodes[1].rewards[0, 0]) == tr["rewards"][1]
    want = d3rlpy.ActionSpace.CONTINUOUS if get_spec(task).continuous else d3rlpy.ActionSpace.DISCRETE
    assert ds.dataset_info.action_space == want


def test_the_first_frame_seen_at_evaluation_is_encoded_as_in_the_dataset(tiny_data):
    """Resetting the real scene of a training object and encoding its first frame gives the dataset's
    first per-frame feature: the observation the policy sees in a trial is the one it was trained on."""
    from ise.data.index import row_value
    from ise.encoders import make_encoder
    from ise.envs import make_env

    emb, rows = _task(tiny_data, "push_bar")
    row = rows.iloc[0]
    env = make_env("push_bar", image_size=64)  # the smoke params' envs.image_size
    try:
        env.reset(seed=int(row["seed"]), options={"hidden": row_value(row, "hidden")})
        f = make_encoder("pixels").encode_frames(env.observe("object")["rgb"][None])[0]
    finally:
        env.close()
    assert np.allclose(f, first_frame_features(emb["raw"], F)[0], atol=1e-5)


@pytest.fixture(scope="module")
def trained(tiny_data, tmp_path_factory):
    from ise.baselines.train import train_all

    out = tmp_path_factory.mktemp("baselines")
    return out, train_all(TINY, tiny_data["raw"], tiny_data["emb"], out, F, tracking=False)


def test_tiny_training_of_each_algorithm_and_resume(trained, tiny_data):
    from ise.baselines.train import MODEL_FILE, load_trained, train_all

    out, metas = trained
    classes = {(a, t): m["d3rlpy_class"] for a, ms in metas.items() for t, m in ms.items()}
    assert classes == {("bc", "push_bar"): "BC", ("bc", "open_box"): "DiscreteBC",
                       ("cql", "push_bar"): "CQL", ("cql", "open_box"): "DiscreteCQL"}
    for algo in ("bc", "cql"):
        for task in TASKS:
            m = metas[algo][task]
            _, rows = _task(tiny_data, task)
            train = rows[rows["split"] == "train"]
            # BC imitates the successful attempts (bc_data: success), CQL learns from every attempt
            assert m["n_transitions"] == (int(train["success"].sum()) if algo == "bc" else len(train))
            assert m["n_steps"] == 20 and all(np.isfinite(v) for v in m["final_losses"].values())
            model, spec, _ = load_trained(out, algo, task)
            pred = model.predict(np.zeros((3, spec.size), np.float32))
            if task == "push_bar":
                assert pred.shape == (3, 1) and np.all((pred >= -0.19 - 1e-6) & (pred <= 0.19 + 1e-6))
            else:
                assert set(pred.tolist()) <= {0, 1}
    stamp = (out / "cql" / "open_box" / MODEL_FILE).stat().st_mtime_ns
    again = train_all(TINY, tiny_data["raw"], tiny_data["emb"], out, F, tracking=False)  # resumes: nothing retrained
    assert again == metas and (out / "cql" / "open_box" / MODEL_FILE).stat().st_mtime_ns == stamp
    more = TINY.model_copy(update={"algos": ["cql"], "tasks": ["open_box"], "n_steps": 30})
    assert train_all(more, tiny_data["raw"], tiny_data["emb"], out, F, tracking=False)["cql"]["open_box"]["n_steps"] == 30


@pytest.mark.parametrize("algo", ["bc", "cql"])
@pytest.mark.parametrize("task", TASKS)
def test_a_policy_trial_runs_in_the_real_scene(trained, tiny_data, algo, task):
    from ise.baselines.policy import build_policy_context, run_policy_trial
    from ise.envs.calibration import eval_hidden

    out, _ = trained
    ctx = build_policy_context(algo, task, {"baselines": out, "embeddings": tiny_data["emb"], "weights": None})
    p = EvaluateParams(max_attempts=3)
    try:
        seed = 200_000
        res = run_policy_trial(ctx, p, seed, eval_hidden(task, seed), record=True)
        att = res["attempts"]
        assert 1 <= len(att) <= 3 and res["replans"] == (len(att) - 1 if res["solved"] else 2)
        assert all(not a["success"] for a in att[:-1]) and res["solved"] == att[-1]["success"]
        spec = get_spec(task)
        for a in att:
            assert a["seconds"]["encode"] > 0 and a["seconds"]["policy"] > 0 and a["seconds"]["execute"] > 0
            if spec.continuous:
                assert spec.guess_low <= a["guess"] <= spec.guess_high and "guess_error" in a
            else:
                assert a["guess"] in spec.modes and "guess_correct" in a
        assert res["videos"][0]["candidates"] is None and res["videos"][0]["execution"].shape[1:] == (128, 128, 3)
        again = run_policy_trial(ctx, p, seed, eval_hidden(task, seed))  # deterministic given seed and θ
        assert [a["guess"] for a in again["attempts"]] == [a["guess"] for a in att]
    finally:
        ctx.env.close()


@pytest.mark.parametrize("task", TASKS)
def test_the_first_frame_pca_spans_only_the_training_layouts(tiny_data, task):
    # a layout's objects share their first frame: n layouts span n - 1 directions, and a component beyond
    # them (no training variance) would be blown up by the standardising scaler on a held-out scene
    emb, rows = _task(tiny_data, task)
    assert fit_observation_spec(task, "pixels", rows, emb, F, 32).frame_components.shape[0] == 0  # 1 training layout
    rows = rows.assign(split="train")  # every layout a training one: 3 layouts, 2 directions
    spec = fit_observation_spec(task, "pixels", rows, emb, F, 32)
    assert rows["layout"].nunique() == 3 and spec.frame_components.shape[0] == 2
    frames = first_frame_features(np.asarray(emb["raw"]), F)
    proj = (frames - spec.frame_mean) @ spec.frame_components.T
    assert np.all(proj.std(axis=0) > 1e-3 * np.abs(frames).mean())
