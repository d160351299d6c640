"""train.p_loo: the leave-layout-out form of a training object's embedding, and how clips draw it."""

import numpy as np
import pandas as pd
import torch

from ise.data.datamodule import ClipSet
from ise.data.embeddings import build_task_embeddings, leave_layout_out_pca


def _embeddings(raw_of_layout, splits, per_layout=2):
    """Embeddings of ``per_layout`` objects per layout (one successful video each), features given."""
    rows, raw = [], []
    for lay, (feats, split) in enumerate(zip(raw_of_layout, splits)):
        for j in range(per_layout):
            obj = lay * per_layout + j
            rows.append({"task": "push_bar", "object_id": obj, "hidden": str(j), "guess": str(j), "success": True,
                         "correct": True, "split": split, "key": f"k{obj}", "seed": lay, "layout": lay})
            raw.append(feats[j])
    index = pd.DataFrame(rows)
    emb = build_task_embeddings(index, np.stack(raw).astype(np.float32), 4, "l2")
    layout = dict(zip(index["object_id"], index["layout"]))
    return emb, layout


def test_leave_layout_out_equals_the_projection_when_other_layouts_span_the_video():
    # every layout's videos lie in one 3-dim subspace that each set of 3 other layouts spans: refitting
    # PCA without a layout loses nothing, so its leave-layout-out embedding is its usual one
    rng = np.random.default_rng(0)
    basis = rng.normal(size=(3, 20))
    layouts = [rng.normal(size=(2, 3)) @ basis for _ in range(5)]
    emb, layout = _embeddings(layouts, ["train"] * 4 + ["val"])
    loo = leave_layout_out_pca(emb, layout)
    train = emb["object_split"] == "train"
    assert np.isnan(loo[~train]).all() and not np.isnan(loo[train]).any()
    np.testing.assert_allclose(loo[train], emb["canonical_pca"][train], atol=1e-4)
    np.testing.assert_allclose(np.linalg.norm(loo[train], axis=1), 1.0, atol=1e-5)


def test_leave_layout_out_drops_what_only_the_layout_itself_shows():
    # layout 0 alone has a component along `own`: the other layouts' videos span 4 dimensions (the
    # PCA's k) that do not include it, so refitted without layout 0, PCA cannot represent that part
    rng = np.random.default_rng(1)
    basis = rng.normal(size=(4, 20))
    own = np.zeros(20)
    own[0] = 5.0
    basis[:, 0] = 0.0
    layouts = [rng.normal(size=(2, 4)) @ basis for _ in range(4)]
    layouts[0] = layouts[0] + own
    emb, layout = _embeddings(layouts, ["train"] * 4)
    loo = leave_layout_out_pca(emb, layout)
    first = np.array([layout[int(o)] == 0 for o in emb["object_ids"]])
    assert np.abs(loo[first] - emb["canonical_pca"][first]).max() > 0.1
    # what survives is the part the other layouts span: the video without its `own` component
    x = emb["canonical"][first].copy()
    x[:, 0] = 0.0
    z = (x - emb["pca_mean"]) @ emb["pca_components"].T
    np.testing.assert_allclose(loo[first], z / np.linalg.norm(z, axis=1, keepdims=True), atol=1e-4)


def _clips(p_loo, p_cross=0.0):
    n = 6
    states = np.arange(n * 2, dtype=np.float32).reshape(n, 2)
    loo = -states
    loo[-1] = np.nan  # an object without a leave-layout-out form (not a training object)
    return ClipSet(videos=np.zeros((n, 8, 4, 4, 3), np.uint8), task=np.zeros(n, np.int64),
                   state_idx=np.arange(n), states=states, success=np.ones(n, bool), keys=[str(i) for i in range(n)],
                   object_id=np.arange(n), cross_idx=np.full((n, 1), -1), p_cross=p_cross,
                   loo_states=loo, p_loo=p_loo), states, loo


def test_clips_draw_the_leave_layout_out_form_with_probability_p_loo():
    clips, states, loo = _clips(p_loo=1.0)
    for i in range(5):
        np.testing.assert_array_equal(clips[i]["state"].numpy(), loo[i])
    np.testing.assert_array_equal(clips[5]["state"].numpy(), states[5])  # none: its own embedding

    clips, states, loo = _clips(p_loo=0.5)
    torch.manual_seed(0)
    got = [bool((clips[i % 5]["state"].numpy() == loo[i % 5]).all()) for i in range(400)]
    assert 0.4 < np.mean(got) < 0.6

    # off: every clip its own embedding, and no random draw is spent (the default model's stream)
    clips, states, _ = _clips(p_loo=0.0)
    torch.manual_seed(0)
    for i in range(5):
        np.testing.assert_array_equal(clips[i]["state"].numpy(), states[i])
    after = torch.rand(())
    torch.manual_seed(0)
    assert torch.equal(after, torch.rand(()))
