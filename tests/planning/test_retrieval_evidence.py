"""benchmarks/retrieval_evidence.py on synthetic features whose answer is known."""

from __future__ import annotations

import json

import numpy as np


def _emb(rng, noise: float):
    """9 θ values; training: 4 layouts × 9 θ × (2 failures + 1 success); held out: 6 objects × 3 failures.
    A video's feature is θ as a direction in 2 of 16 coordinates plus Gaussian noise in all (``pca``: it
    normalised; ``raw``: it repeated over 8 frames)."""
    grid = np.round(np.linspace(-0.18, 0.18, 9), 3)
    rows = []
    obj = 0
    for split, n_obj in (("train", 36), ("val", 6)):
        for i in range(n_obj):
            theta = grid[i % 9] if split == "train" else grid[(2 * i + 1) % 9]
            for a in range(3):
                success = split == "train" and a == 2
                rows.append((obj, split, theta, success))
            obj += 1
    angle = np.array([t for _, _, t, _ in rows]) / 0.18 * np.pi / 2  # θ as a direction, which unit norm keeps
    raw = np.concatenate([np.stack([np.cos(angle), np.sin(angle)], 1), np.zeros((len(rows), 14))], 1)
    raw = raw + rng.standard_normal(raw.shape) * noise
    pca = raw / np.linalg.norm(raw, axis=1, keepdims=True)
    raw = np.tile(raw, (1, 8)).astype(np.float32)  # 8 frames of 16 values each
    return {"hidden": np.array([repr(float(t)) for _, _, t, _ in rows]), "split": np.array([r[1] for r in rows]),
            "success": np.array([r[3] for r in rows]), "object_id": np.array([r[0] for r in rows]),
            "raw": raw, "pca": pca}, grid


def test_combined_failures_place_theta_at_least_as_well_as_the_latest(load_script):
    bench = load_script("benchmarks/retrieval_evidence.py")
    rng = np.random.default_rng(0)
    emb, grid = _emb(rng, noise=0.2)
    res = bench.task_evidence(emb, tau=0.1, half_step=float(np.diff(grid).min()) / 2)
    assert res["n_queries"] == 18 and res["n_database"] == 108
    assert 0 <= res["nearest"]["raw"] < res["random_error"]
    latest, post = res["combined"]["latest"], res["combined"]["posterior"]
    assert set(latest) == set(post) == {"1", "2", "3"}
    assert np.isclose(latest["1"]["expected_error"], post["1"]["expected_error"])  # one failure: the same p
    # independent noisy failures: their product places θ better than the latest alone, and better with more
    assert post["3"]["expected_error"] < latest["3"]["expected_error"]
    assert post["3"]["expected_error"] < post["1"]["expected_error"]
    assert post["3"]["mass_within_half_step"] > latest["3"]["mass_within_half_step"]
    json.dumps(res)  # what main() writes


def test_trial_retrievals_reads_the_executed_and_the_best_candidate(load_script, tmp_path):
    bench = load_script("benchmarks/retrieval_evidence.py")
    (tmp_path / "ours").mkdir()
    trial = {"hidden": 0.1, "attempts": [{"attempt": 0}, {"retrieved_hidden": ["0.05", "0.105"], "picked": 0},
                                          {"retrieved_hidden": ["0.1", "-0.1"], "picked": 0}]}
    (tmp_path / "ours" / "push_bar.jsonl").write_text(json.dumps(trial) + "\n")
    got = bench.trial_retrievals(tmp_path, "push_bar", 0.0075)["ours"]
    assert got["n_attempts"] == 2
    assert np.isclose(got["picked_median"], (0.05 + 0.0) / 2) and got["picked_within_half_step"] == 0.5
    assert np.isclose(got["best_median"], 0.0025) and got["best_within_half_step"] == 1.0
