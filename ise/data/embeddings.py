"""State embeddings: video features, per-task PCA, canonical embeddings per object (design §2).

Paper: encode each dataset video with E (F = 8 frames uniformly subsampled, per-frame features
concatenated), fit PCA on all video features of a task; for each object ID the *canonical embedding*
is the feature of one of its successful videos. As in the reference (design §A4), the canonical
embedding conditioning the video model is the raw encoder feature; the PCA projection (L2-normalised)
is what retrieval compares. PCA is fitted on the training split only, so val/test objects stay unseen.

``data/embeddings/<encoder>/<task>.npz`` holds, per episode (rows aligned with ``keys``): ``raw``
(N, F·D), ``pca`` (N, k); per object (aligned with ``object_ids``): ``canonical`` (raw),
``canonical_pca``, ``canonical_key``, ``object_hidden``, ``object_split``; and ``pca_mean``,
``pca_components``, ``distance``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def fit_pca(features: np.ndarray, dim: int, seed: int = 0):
    """scikit-learn PCA with ``dim`` components (capped by the sample count) fitted on ``features``."""
    from sklearn.decomposition import PCA

    k = int(min(dim, features.shape[0], features.shape[1]))
    return PCA(n_components=k, svd_solver="full", random_state=seed).fit(features)


def project(pca, features: np.ndarray) -> np.ndarray:
    """PCA projection, L2-normalised per row (design §A4)."""
    z = pca.transform(features).astype(np.float32)
    return z / np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-12)


def canonical_rows(index) -> dict[int, int]:
    """Object ID → row (position in ``index``) of its canonical video.

    The correct-guess attempt if it succeeded, else another successful attempt; objects with no
    successful video (the physics failed even the correct guess) get none and are left out.
    """
    out = {}
    for obj, grp in index.reset_index(drop=True).groupby("object_id"):
        wins = grp[grp["success"]]
        if wins.empty:
            continue
        correct = wins[wins["correct"]]
        out[int(obj)] = int((correct if not correct.empty else wins).index[0])
    return out


def build_task_embeddings(index, raw: np.ndarray, pca_dim: int, distance: str) -> dict[str, np.ndarray]:
    """Everything stored in ``<task>.npz`` for one task's episodes (``index`` rows aligned with ``raw``)."""
    index = index.reset_index(drop=True)
    train = (index["split"] == "train").to_numpy()
    if train.sum() < 2:
        raise ValueError(f"task {index['task'].iloc[0]}: need at least 2 training videos to fit PCA, got {train.sum()}")
    pca = fit_pca(raw[train], pca_dim)
    z = project(pca, raw)
    components, explained = pca.components_.astype(np.float32), pca.explained_variance_ratio_.astype(np.float32)
    if z.shape[1] < pca_dim:
        # fewer training videos than pca_dim (the door's 20): zero components up to pca_dim, so every
        # task's state vectors have one size (the shared model's); projections and norms are unchanged
        pad = pca_dim - z.shape[1]
        z = np.pad(z, ((0, 0), (0, pad)))
        components = np.pad(components, ((0, pad), (0, 0)))
        explained = np.pad(explained, (0, pad))
    canon = canonical_rows(index)
    objs = np.array(sorted(canon), dtype=np.int32)
    rows = np.array([canon[o] for o in objs], dtype=np.int64)
    first = index.groupby("object_id").head(1).set_index("object_id")
    return {
        "keys": index["key"].to_numpy().astype(str),
        "object_id": index["object_id"].to_numpy().astype(np.int32),
        "split": index["split"].to_numpy().astype(str),
        "success": index["success"].to_numpy().astype(bool),
        "hidden": index["hidden"].to_numpy().astype(str),
        "guess": index["guess"].to_numpy().astype(str),
        "raw": raw.astype(np.float32),
        "pca": z,
        "pca_mean": pca.mean_.astype(np.float32),
        "pca_components": components,
        "pca_explained": explained,
        "object_ids": objs,
        "canonical": raw[rows].astype(np.float32),
        "canonical_pca": z[rows],
        "canonical_key": index["key"].to_numpy().astype(str)[rows],
        "object_hidden": first.loc[objs, "hidden"].to_numpy().astype(str),
        "object_split": first.loc[objs, "split"].to_numpy().astype(str),
        "distance": np.array(distance),
    }


def pca_basis(emb: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, float]:
    """(mean (D,), components (k, D), scale) of one task's PCA, where ``scale`` is the median norm of
    the training videos' projections: ``mean + scale · z @ components`` approximately inverts the
    L2-normalised projection ``z`` (the norm it divides out varies by ±15 % on the default data)."""
    train = emb["split"] == "train"
    proj = (emb["raw"][train] - emb["pca_mean"]) @ emb["pca_components"].T
    return emb["pca_mean"], emb["pca_components"], float(np.median(np.linalg.norm(proj, axis=1)))


def leave_layout_out_pca(emb: dict[str, np.ndarray], layout: dict[int, int]) -> np.ndarray:
    """Per object (rows aligned with ``emb["object_ids"]``): the training objects' ``canonical_pca`` as
    it would be had their layout been held out (NaN rows for the val / test objects).

    For each training layout, PCA is refitted on the training videos of the *other* layouts; the
    layout's canonical videos are reconstructed from that basis and projected with the task's PCA as
    usual (L2-normalised). A held-out scene's own embedding is made the same way: only the part of
    its video the training layouts explain survives the projection. ``layout``: object ID → layout.
    """
    k = emb["pca_components"].shape[0]
    row_layout = np.array([layout[int(o)] for o in emb["object_id"]])
    obj_layout = np.array([layout[int(o)] for o in emb["object_ids"]])
    train_rows, train_objs = emb["split"] == "train", emb["object_split"] == "train"
    out = np.full((len(emb["object_ids"]), k), np.nan, dtype=np.float32)
    for lay in np.unique(obj_layout[train_objs]):
        fit = train_rows & (row_layout != lay)
        sel = train_objs & (obj_layout == lay)
        if fit.sum() < 2:
            raise ValueError(f"leave-layout-out PCA: layout {lay} is the only training layout with videos")
        pca = fit_pca(emb["raw"][fit], k)
        recon = pca.inverse_transform(pca.transform(emb["canonical"][sel]))
        z = (recon - emb["pca_mean"]) @ emb["pca_components"].T
        out[sel] = z / np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-12)
    return out


def save_embeddings(path: Path, data: dict[str, np.ndarray]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.npz")
    np.savez(tmp, **data)
    tmp.replace(path)


def load_embeddings(path: Path) -> dict[str, np.ndarray]:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"embeddings {path} are missing: run `dvc repro encode`")
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}
