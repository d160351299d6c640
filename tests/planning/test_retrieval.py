"""Retrieval formula p_i ∝ exp(−d_i/τ) and the retrieval-quality metric."""

from __future__ import annotations

import numpy as np
import pytest

from ise.eval.metrics import retrieval_quality
from ise.planning.retrieval import distances, posterior_probs, retrieval_probs, sample_entries


def test_distances_match_definitions():
    q = np.array([[1.0, 0.0]])
    db = np.array([[1.0, 0.0], [0.0, 2.0], [-3.0, 0.0]])
    assert np.allclose(distances(q, db, "cosine"), [[0.0, 1.0, 2.0]])
    assert np.allclose(distances(q, db, "l2"), [[0.0, np.sqrt(5), 4.0]])
    with pytest.raises(ValueError, match="unknown distance"):
        distances(q, db, "dot")


def test_probs_follow_the_paper_formula_and_tau_limits():
    q = np.array([[0.0, 0.0]])
    db = np.array([[0.1, 0.0], [0.3, 0.0], [1.0, 0.0]])
    d = np.array([0.1, 0.3, 1.0])
    p = retrieval_probs(q, db, 0.2, "l2")[0]
    ref = np.exp(-d / 0.2) / np.exp(-d / 0.2).sum()
    assert np.allclose(p, ref)
    assert retrieval_probs(q, db, 1e-4, "l2")[0].argmax() == 0 and retrieval_probs(q, db, 1e-4, "l2")[0, 0] > 0.999
    assert np.allclose(retrieval_probs(q, db, 1e4, "l2")[0], 1 / 3, atol=1e-3)
    with pytest.raises(ValueError, match="tau must be > 0"):
        retrieval_probs(q, db, 0.0, "l2")


def test_sampling_follows_probs():
    p = np.array([[0.8, 0.2, 0.0]])
    idx = sample_entries(p, 4000, np.random.default_rng(0))
    assert idx.shape == (1, 4000) and not (idx == 2).any()
    assert abs((idx == 0).mean() - 0.8) < 0.03


def test_posterior_with_one_failure_is_the_paper_formula():
    rng = np.random.default_rng(0)
    db, q = rng.standard_normal((12, 3)), rng.standard_normal((1, 3))
    hidden = np.repeat(["-0.1", "0.0", "0.1"], 4)  # every θ holds as many entries
    tau = 0.3
    assert np.allclose(posterior_probs(-distances(q, db, "l2") / tau, hidden), retrieval_probs(q, db, tau, "l2")[0])


def test_posterior_combines_the_failures_as_a_product_over_theta():
    # θ a, b, c with two entries each; failure 1 fits a and b equally (c far), failure 2 fits b and c
    hidden = np.array(["a", "a", "b", "b", "c", "c"])
    d = np.array([[0.0, 0.0, 0.0, 0.0, 5.0, 5.0],
                  [5.0, 5.0, 0.0, 1.0, 0.0, 0.0]])
    tau = 1.0
    p = posterior_probs(-d / tau, hidden)
    lik = np.exp(-d / tau).reshape(2, 3, 2).mean(axis=2)  # (failure, θ): mean over θ's entries
    post = lik.prod(axis=0) / lik.prod(axis=0).sum()
    assert np.isclose(p.sum(), 1.0)
    assert np.allclose([p[0:2].sum(), p[2:4].sum(), p[4:6].sum()], post)
    assert post.argmax() == 1  # b, the only θ both failures fit
    # within θ the latest failure splits the mass: b's first entry is nearer to failure 2
    assert np.isclose(p[2] / p[3], np.exp(1.0))
    # the latest failure alone (the paper's query) prefers c, which failure 1 ruled out
    latest = posterior_probs(-d[1:] / tau, hidden)
    assert latest[4:6].sum() > latest[2:4].sum() > 0.3


def test_posterior_gives_every_theta_the_same_prior_and_survives_a_tiny_tau():
    d = np.array([[0.0, 0.0, 0.0, 0.0, 0.0]])
    # θ a has four entries, b one: equally near, so each θ gets half (the paper's formula gives a 4/5)
    p = posterior_probs(-d, np.array(["a", "a", "a", "a", "b"]))
    assert np.isclose(p[:4].sum(), 0.5) and np.isclose(p[4], 0.5)
    # each failure favours another θ by distances that underflow exp at this τ: no nan, and the
    # product settles on the θ with the smaller total distance
    d = np.array([[0.0, 0.3], [0.5, 0.0]])
    p = posterior_probs(-d / 1e-4, np.array(["a", "b"]))
    assert np.isfinite(p).all() and np.isclose(p.sum(), 1.0) and p[1] > 0.999
    with pytest.raises(ValueError, match="3 logits per failure for 2 entries"):
        posterior_probs(np.zeros((1, 3)), np.array(["a", "b"]))


def _emb(hidden_db, hidden_q, feats_db, feats_q):
    n, m = len(hidden_db), len(hidden_q)
    return {
        "split": np.array(["train"] * n + ["val"] * m),
        "success": np.zeros(n + m, bool),
        "hidden": np.array([repr(float(h)) if not isinstance(h, str) else h for h in list(hidden_db) + list(hidden_q)]),
        "pca": np.array(list(feats_db) + list(feats_q), float),
        "distance": np.array("l2"),
    }


def test_retrieval_quality_beats_random_when_features_carry_theta():
    th = np.linspace(-0.18, 0.18, 9)
    emb = _emb(th, [0.0, 0.09], [[t, 0] for t in th], [[0.0, 0], [0.09, 0]])
    q = retrieval_quality(emb, [0.01, 100.0], continuous=True)
    assert q["nearest"] == pytest.approx(0.0, abs=1e-9)
    assert q["by_tau"]["0.01"]["expected"] < 0.01 < q["random"]
    assert q["by_tau"]["100"]["expected"] == pytest.approx(q["random"], rel=0.01)
    disc = _emb(["lift", "slide"] * 3, ["lift"], [[0, 0], [1, 0]] * 3, [[0.1, 0]])
    d = retrieval_quality(disc, [0.01], continuous=False)
    assert d["random"] == 0.5 and d["nearest"] == 1.0


def test_nearest_layout_keeps_the_theta_and_moves_to_the_most_similar_training_scene():
    from ise.encoders import make_encoder
    from ise.planning.retrieval import Retriever

    rng = np.random.default_rng(0)
    enc = make_encoder("pixels")
    # three training layouts (first frames of brightness 40, 120, 200) × two θ, and one val object
    scenes = [np.full((8, 16, 16, 3), v, np.uint8) for v in (40, 120, 200)]
    objs = [(lay, th) for lay in range(3) for th in ("lift", "slide")] + [(1, "lift")]
    canonical = np.stack([enc.encode(scenes[lay][None])[0] + (0.01 if th == "slide" else 0.0) for lay, th in objs])
    emb = {"split": np.array(["train"] * 6 + ["val"]), "pca": rng.standard_normal((7, 4)),
           "object_id": np.arange(7), "object_ids": np.arange(7), "hidden": np.array([t for _, t in objs]),
           "object_hidden": np.array([t for _, t in objs]), "object_split": np.array(["train"] * 6 + ["val"]),
           "canonical": canonical.astype(np.float32), "pca_mean": np.zeros(canonical.shape[1], np.float32),
           "pca_components": rng.standard_normal((4, canonical.shape[1])).astype(np.float32),
           "distance": np.array("l2")}
    r = Retriever(emb, enc, states=np.arange(7)[:, None].astype(np.float32))
    scene = np.full((16, 16, 3), 190, np.uint8)  # looks like layout 2
    assert r.nearest_layout([0, 1, 6], scene) == [4, 5, 4]  # same θ, layout 2; the val object maps to training
    assert r.nearest_layout([4], np.full((16, 16, 3), 45, np.uint8)) == [0]
    got = r.sample(np.stack([scenes[0]]), 5, 0.1, np.random.default_rng(1), first_frame=scene)
    assert set(got["states"][:, 0].astype(int)) <= {4, 5}


def test_nearest_layout_by_object_mask_follows_the_object_not_the_frame():
    from ise.encoders import make_encoder
    from ise.planning.retrieval import Retriever, mask_signature

    rng = np.random.default_rng(0)
    enc = make_encoder("pixels")
    # two training layouts × two θ: their frames alike, their objects (8 px squares) far apart
    frame = np.full((8, 16, 16, 3), 100, np.uint8)
    masks = [np.zeros((128, 128), bool) for _ in range(2)]
    masks[0][10:18, 10:18] = True
    masks[1][100:108, 90:98] = True
    objs = [(lay, th) for lay in range(2) for th in ("lift", "slide")]
    canonical = np.stack([enc.encode(frame[None])[0] + 0.01 * lay for lay, _ in objs]).astype(np.float32)
    emb = {"split": np.array(["train"] * 4), "pca": rng.standard_normal((4, 4)), "object_id": np.arange(4),
           "object_ids": np.arange(4), "hidden": np.array([t for _, t in objs]),
           "object_hidden": np.array([t for _, t in objs]), "object_split": np.array(["train"] * 4),
           "canonical": canonical, "pca_mean": np.zeros(canonical.shape[1], np.float32),
           "pca_components": rng.standard_normal((4, canonical.shape[1])).astype(np.float32),
           "distance": np.array("l2")}
    r = Retriever(emb, enc, states=np.arange(4)[:, None].astype(np.float32))
    scene_mask = np.zeros((128, 128), bool)
    scene_mask[98:106, 92:100] = True  # a few px off layout 1's object
    assert r.nearest_layout([0, 1], frame[0], scene_mask) == [0, 1]  # no layout masks: by frame (layout 0)
    with pytest.raises(ValueError, match="3 mask signatures for 4 objects"):
        r.set_layout_masks(np.zeros((3, 4)))
    r.set_layout_masks(np.stack([mask_signature(masks[lay]) for lay, _ in objs]))
    assert r.nearest_layout([0, 1], frame[0], scene_mask) == [2, 3]  # θ kept, layout 1's object is nearest
    with pytest.raises(ValueError, match="pass the scene's mask"):
        r.nearest_layout([0], frame[0])
    # the signature's L2 grows with the offset, so a near miss beats a far one
    sig = mask_signature(scene_mask)
    near, far = (np.linalg.norm(sig - mask_signature(np.roll(scene_mask, k, axis=1))) for k in (2, 8))
    assert 0 < near < far


def test_layout_mask_signatures_render_each_training_scene_in_a_real_env():
    import pandas as pd

    from ise.envs import make_env
    from ise.planning.retrieval import layout_mask_signatures, mask_signature
    from ise.planning.step import observe

    env = make_env("turn_faucet", image_size=64)
    rows = pd.DataFrame({"object_id": [0, 0, 1, 2], "seed": [40000, 40000, 40001, 40002],
                         "hidden": ["open", "open", "close", "open"], "hidden_value": [np.nan] * 4})
    sig = layout_mask_signatures(env, rows, np.array([2, 0, 1]))
    assert sig.shape == (3, 32 * 32) and (sig.sum(axis=1) > 0).all()
    scene = observe(env, 40001, "open")  # layout of object 1 with the other θ: the same first-frame mask
    d = np.linalg.norm(sig - mask_signature(scene.mask)[None], axis=1)
    assert d.argmin() == 2 and d[2] < 1e-6
    env.close()
