"""Joint training data (issue 24's door beside the suite): clip sets from several sources concatenated
with their state rows offset, and embeddings of a task with fewer training videos than the PCA size."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ise.data.datamodule import ClipSet, concat_clips
from ise.data.embeddings import build_task_embeddings


def _clips(n: int, n_states: int, task: int, p_cross: float = 0.5) -> ClipSet:
    rng = np.random.default_rng(task)
    state_idx = np.arange(n) % n_states
    state_idx[-1] = -1  # a clip without an embedding (an object with no success video)
    cross = np.stack([(state_idx + 1) % n_states, np.full(n, -1)], axis=1)
    return ClipSet(videos=rng.integers(0, 255, (n, 8, 4, 4, 3), dtype=np.uint8), task=np.full(n, task),
                   state_idx=state_idx, states=rng.normal(size=(n_states, 6)).astype(np.float32),
                   success=np.arange(n) % 2 == 0, keys=[f"{task}-{i}" for i in range(n)], object_id=np.arange(n),
                   cross_idx=cross, p_cross=p_cross)


def test_concatenated_clips_keep_each_clips_embedding_and_same_theta_alternatives():
    a, b = _clips(5, 3, 0), _clips(4, 2, 6)
    both = concat_clips([a, b])
    assert len(both) == 9 and both.states.shape == (5, 6)
    for i in range(9):
        src, j = (a, i) if i < 5 else (b, i - 5)
        own, mine = src.state_idx[j], both.state_idx[i]
        assert (own < 0 and mine < 0) or np.array_equal(both.states[mine], src.states[own])
        for alt_src, alt in zip(src.cross_idx[j], both.cross_idx[i]):
            assert (alt_src < 0 and alt < 0) or np.array_equal(both.states[alt], src.states[alt_src])
        assert both.keys[i] == src.keys[j] and both.task[i] == src.task[j]
        assert np.array_equal(both.videos[i], src.videos[j])
    assert concat_clips([a]) is a
    with pytest.raises(ValueError, match="p_cross"):
        concat_clips([a, _clips(4, 2, 6, p_cross=0.0)])


def test_a_task_with_fewer_training_videos_than_pca_dim_gets_zero_components_up_to_it():
    rng = np.random.default_rng(0)
    n = 6  # 4 training videos: PCA finds at most 4 components
    index = pd.DataFrame({"task": "open_door", "object_id": [0, 0, 1, 1, 2, 2], "attempt": [0, 1] * 3,
                          "hidden": ["push", "push", "pull", "pull", "push", "push"],
                          "guess": ["pull", "push", "push", "pull", "pull", "push"],
                          "success": [False, True] * 3, "correct": [False, True] * 3,
                          "split": ["train"] * 4 + ["test"] * 2, "key": [f"k{i}" for i in range(n)]})
    raw = rng.normal(size=(n, 20)).astype(np.float32)
    emb = build_task_embeddings(index, raw, 8, "l2")
    assert emb["pca"].shape == (6, 8) and emb["canonical_pca"].shape == (3, 8)
    assert emb["pca_components"].shape == (8, 20) and (emb["pca_explained"] > 0).sum() <= 4
    assert np.allclose(emb["pca"][:, 4:], 0) and np.allclose(np.linalg.norm(emb["pca"], axis=1), 1, atol=1e-5)
    # the padded basis projects as the unpadded one (retrieval and the guide read it)
    z = (raw - emb["pca_mean"]) @ emb["pca_components"].T
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    assert np.allclose(z, emb["pca"], atol=1e-5)
