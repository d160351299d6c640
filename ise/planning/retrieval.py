"""Retrieval module: sample a dataset entry close to the latest failed interaction (design §2, step 5).

Paper: encode the failed interaction with the context encoder E, compare it with every dataset
video's feature, and sample entry i with probability

    p_i ∝ exp(−d_i / τ),      d_i = K(E(query), E(v_i))

then return the *canonical embedding* of the sampled entry's object. Symbols: ``query`` = E(query)
(PCA-projected, L2-normalised), ``database`` = the E(v_i) stacked, ``tau`` = τ, ``distance`` = K
(``cosine``: 1 − cos, for DINOv2 and CLIP features; ``l2``: Euclidean, otherwise).

The reference code instead used softmax(0.3 · cos), i.e. it *multiplied* the similarity by its
"temperature": with cosines in [−1, 1] the best-to-worst probability ratio is at most e^0.6 ≈ 1.8,
so its retrieval was close to uniform (design §A6). τ here divides, as the paper writes it.
"""

from __future__ import annotations

import cv2
import numpy as np

from ise.data.index import row_value
from ise.distances import Distance, distances, retrieval_probs  # noqa: F401  (re-exported: the module's formula)
from ise.encoders import subsample_indices


#: object-mask signature: masks area-downsampled to this side, then blurred with this σ (px of it), so
#: the L2 distance of two signatures falls off smoothly with the objects' offset and rotation
MASK_SIZE, MASK_SIGMA = 32, 3.0


def mask_signature(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool object mask → the flat float vector whose L2 distances compare two layouts' objects."""
    m = cv2.resize(np.asarray(mask, np.float32), (MASK_SIZE, MASK_SIZE), interpolation=cv2.INTER_AREA)
    return cv2.GaussianBlur(m, (0, 0), MASK_SIGMA).ravel()


def layout_mask_signatures(env, rows, object_ids) -> np.ndarray:
    """(objects, MASK_SIZE²): the signature of each object's first-frame task-object mask, rendered in
    its own scene (seed, θ from the task's index ``rows``, a DataFrame) by ``env``, in ``object_ids``
    order (the embeddings' rows). θ does not change a first frame (it is only needed to reset), so
    each layout (seed) is rendered once."""
    first = rows.drop_duplicates("object_id").set_index("object_id")
    by_seed: dict[int, np.ndarray] = {}
    out = []
    for o in np.asarray(object_ids).astype(int):
        r = first.loc[o]
        seed = int(r["seed"])
        if seed not in by_seed:
            env.reset(seed=seed, options={"hidden": row_value(r, "hidden")})
            by_seed[seed] = mask_signature(env.render_segmentation("object"))
        out.append(by_seed[seed])
    return np.stack(out)


def posterior_probs(logits: np.ndarray, entry_hidden: np.ndarray) -> np.ndarray:
    """p over the N entries from every failed interaction at once: the ``ours_posterior`` extension.

    ``logits`` (Q, N) = −d_qi / τ, one row per failed interaction of the trial (oldest first);
    ``entry_hidden`` (N,): the θ label of each entry. Each failure q is read as a likelihood of θ, the
    mean over θ's entries of exp(−d_qi / τ) (so every θ value has the same prior weight, however many
    entries it has); the failures are independent evidence, so P(θ | B_I) ∝ Π_q of them. Entry i then
    gets P(θ_i | B_I) times its share of θ_i's entries under the *latest* failure:

        p_i = P(θ_i | B_I) · exp(−d_Qi / τ) / Σ_{j: θ_j = θ_i} exp(−d_Qj / τ).

    With one failure and every θ value holding as many entries, p_i is the paper's exp(−d_i / τ) / Z.
    The paper's retrieval reads only the latest failure, so what it learned from the earlier ones
    survives only through the rejection of plans like theirs; here it accumulates, as a belief over θ
    does (cf. design §5's information floor, which assumes every failure is used).
    """
    logits = np.atleast_2d(np.asarray(logits, np.float64))
    labels, group = np.unique(np.asarray(entry_hidden).astype(str), return_inverse=True)
    n_q, n_groups = len(logits), len(labels)
    if logits.shape[1] != len(group):
        raise ValueError(f"{logits.shape[1]} logits per failure for {len(group)} entries")
    # per failure and θ: the log of the mean of exp(logit) over θ's entries, each group shifted by its
    # own maximum, so that no θ underflows however far its entries lie (any τ)
    peak = np.full((n_q, n_groups), -np.inf)
    for q in range(n_q):
        np.maximum.at(peak[q], group, logits[q])
    e = np.exp(logits - peak[:, group])  # (Q, N), 1 at each θ's nearest entry
    sums = np.stack([np.bincount(group, weights=e[q], minlength=n_groups) for q in range(n_q)])
    log_lik = peak + np.log(sums / np.bincount(group, minlength=n_groups))  # (Q, G)
    log_post = log_lik.sum(axis=0)
    post = np.exp(log_post - log_post.max())
    post /= post.sum()
    within = e[-1] / sums[-1][group]  # the latest failure's share of each entry within its θ
    return post[group] * within


def sample_entries(probs: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """n entry indices per query row (with replacement, as the paper's multinomial)."""
    return np.stack([rng.choice(probs.shape[1], size=n, replace=True, p=row) for row in np.atleast_2d(probs)])


class Retriever:
    """The Retrieval Module of one task over its *training* videos (successes and failures).

    Built from ``data/embeddings/<encoder>/<task>.npz`` (per-episode PCA features, split, object and θ,
    the PCA itself and the canonical embedding per object) and the model's state vectors per object
    (``states``, rows aligned with the npz's ``object_ids``: see :func:`ise.data.datamodule.model_states`).
    A query video is encoded with the same encoder E and projected with the same PCA as the database.
    """

    def __init__(self, emb: dict, encoder, states: np.ndarray, n_frames: int = 8):
        train = np.asarray(emb["split"]) == "train"
        if not train.any():
            raise ValueError("the embeddings have no training videos to retrieve from")
        self.database = np.asarray(emb["pca"])[train]
        self.entry_object = np.asarray(emb["object_id"])[train]
        self.entry_hidden = np.asarray(emb["hidden"])[train]
        self.distance = str(emb["distance"])
        self.mean, self.components = np.asarray(emb["pca_mean"]), np.asarray(emb["pca_components"])
        self.object_row = {int(o): i for i, o in enumerate(emb["object_ids"])}
        missing = sorted({int(o) for o in self.entry_object} - set(self.object_row))
        if missing:
            raise ValueError(f"training objects {missing[:5]} have no canonical embedding (no success video)")
        self.states, self.encoder, self.n_frames = states, encoder, n_frames
        # per object: θ, split and first frame as the encoder sees it (frame 0 of its canonical feature)
        self.object_hidden = np.asarray(emb["object_hidden"]).astype(str)
        self.object_train = np.asarray(emb["object_split"]) == "train"
        canonical = np.asarray(emb["canonical"])
        self.object_first = canonical[:, : canonical.shape[1] // n_frames]
        self.object_masks: np.ndarray | None = None  # per object: mask signature (set_layout_masks)

    def set_layout_masks(self, signatures: np.ndarray) -> None:
        """The object-mask signatures (rows aligned with the objects, :func:`layout_mask_signatures`)
        that :meth:`nearest_layout` then compares with the scene's mask instead of the first frames."""
        if len(signatures) != len(self.object_hidden):
            raise ValueError(f"{len(signatures)} mask signatures for {len(self.object_hidden)} objects")
        self.object_masks = np.asarray(signatures, np.float32)

    def features(self, videos: np.ndarray) -> np.ndarray:
        """uint8 (Q, T, H, W, 3) interaction videos → (Q, k) PCA features, as the database's."""
        sub = videos[:, subsample_indices(videos.shape[1], self.n_frames)]
        z = (self.encoder.encode(sub) - self.mean) @ self.components.T
        return z / np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-12)

    def probs(self, videos: np.ndarray, tau: float, combine: str = "mean") -> np.ndarray:
        """p over the database entries given the failed interactions ``videos`` (Q, T, H, W, 3).

        ``combine="mean"``: the query is their mean distance to each entry (one video: the paper's
        latest failed interaction). ``"posterior"``: every failure is evidence on θ, combined as a
        product (:func:`posterior_probs`, the extension ``ours_posterior`` runs)."""
        d = distances(self.features(videos), self.database, self.distance)
        if combine == "posterior":
            return posterior_probs(-d / tau, self.entry_hidden)
        if combine != "mean":
            raise ValueError(f"unknown combine {combine!r}: choose 'mean' or 'posterior'")
        logits = -d.mean(axis=0) / tau
        p = np.exp(logits - logits.max())
        return p / p.sum()

    def nearest_layout(self, rows: list[int], first_frame: np.ndarray, mask: np.ndarray | None = None) -> list[int]:
        """For each object row, the training object with the same θ on the layout whose first frame is
        nearest to ``first_frame`` (uint8 (H, W, 3), the current scene), by the encoder's distance;
        once :meth:`set_layout_masks` was called, on the layout whose *object* lies nearest to the
        scene's object ``mask`` (H, W; L2 of mask signatures): the arm's start pose, which dominates
        the whole-frame distance, is then left out.

        An extension of the paper's retrieval for crossed data, where every training layout holds every
        θ: the retrieved object stands for its θ, and the same θ is shown in the training scene that
        looks most like this one (what a plan conditioned on it has to transfer is then smallest). It
        reads the *training* objects' θ labels only; the current scene's θ is never used.
        """
        if self.object_masks is not None:
            if mask is None:
                raise ValueError("this Retriever matches layouts by object mask (set_layout_masks): pass the scene's mask")
            d = np.linalg.norm(self.object_masks - mask_signature(mask)[None], axis=1)
        else:
            f0 = self.encoder.encode(first_frame[None, None])[0]
            d = distances(f0[None], self.object_first, self.distance)[0]
        out = []
        for r in rows:
            same = np.nonzero(self.object_train & (self.object_hidden == self.object_hidden[r]))[0]
            out.append(int(same[np.argmin(d[same])]) if len(same) else int(r))
        return out

    def sample(self, videos: np.ndarray, n: int, tau: float, rng: np.random.Generator,
               first_frame: np.ndarray | None = None, mask: np.ndarray | None = None,
               combine: str = "mean") -> dict:
        """n sampled entries → their objects' state vectors (n, D), and for logging the entries' θ.

        With ``first_frame`` (the current scene), each sampled object is replaced by the same-θ training
        object of the nearest layout (:meth:`nearest_layout`; by object ``mask`` once layout masks are set).
        ``combine``: how several query videos are combined (:meth:`probs`).
        """
        p = self.probs(videos, tau, combine)
        entries = sample_entries(p[None], n, rng)[0]
        rows = [self.object_row[int(self.entry_object[i])] for i in entries]
        if first_frame is not None:
            rows = self.nearest_layout(rows, first_frame, mask)
        best = int(np.argmax(p))
        return {"states": self.states[rows], "entries": entries, "hidden": self.entry_hidden[entries],
                "best_object_row": self.object_row[int(self.entry_object[best])]}
