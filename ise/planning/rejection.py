"""Rejection Module (design §2 step 2) and the `attract` alternative.

Rejection picks the candidate farthest from the failed plans: v* = argmax_i min_{F ∈ B_P} K(v_i, F),
with K (``evaluate.reject_kernel``, :func:`make_kernel`) L2 on raw pixels by default (:func:`pixel_l2`),
or the encode stage's feature distance (:class:`FeatureKernel`), L2 over the task object's region
(:class:`MaskedL2`), that feature distance over the object's region only (:class:`MaskedFeatures`) or
DINOv2 cosine (:class:`DinoKernel`). With an empty buffer every candidate ties
and the first is taken. `attract` picks the candidate closest to a target video (the best retrieved
object's successful video).

A kernel that needs the scene (the object mask) has ``for_scene(scene)``, which returns the kernel of
that trial's scene; the replanner calls it before comparing.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ise.distances import distances
from ise.encoders import make_encoder
from ise.encoders.base import WeightsNotFoundError

Kernel = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (n, ...) candidates, (m, ...) videos -> (n, m)


def pixel_l2(candidates: np.ndarray, videos: np.ndarray) -> np.ndarray:
    """L2 distance between flattened videos (float pixels), (n, m)."""
    a = candidates.reshape(len(candidates), -1).astype(np.float64)
    b = videos.reshape(len(videos), -1).astype(np.float64)
    sq = (a**2).sum(1)[:, None] + (b**2).sum(1)[None, :] - 2.0 * a @ b.T
    return np.sqrt(np.maximum(sq, 0.0))


class DinoKernel:
    """K = 1 − cosine between DINOv2 video features (8 frames' CLS tokens concatenated).

    Takes the videos as the replanner holds its candidates and failed plans, float (n, 8, 3, r, r) in
    [−1, 1] at the diffusion resolution (converted to uint8 RGB for the encoder, which resizes them to
    its input), or as uint8 (n, 8, H, W, 3)."""

    def __init__(self, encoder):
        self.encoder = encoder

    def __call__(self, candidates: np.ndarray, videos: np.ndarray) -> np.ndarray:
        return distances(self.encoder.encode(_uint8_videos(candidates)), self.encoder.encode(_uint8_videos(videos)),
                         "cosine")


class FeatureKernel:
    """K = the retrieval distance between the encode stage's features of two videos: the encoder E and
    the PCA of ``data/embeddings`` (:meth:`ise.planning.retrieval.Retriever.features`), compared with
    the distance the embeddings declare (L2 of unit vectors for `pixels`). Offline with the default
    `pixels` encoder; plans enter at their diffusion resolution (E resizes / block-averages them)."""

    def __init__(self, retriever):
        self.retriever = retriever

    def __call__(self, candidates: np.ndarray, videos: np.ndarray) -> np.ndarray:
        r = self.retriever
        return distances(r.features(_uint8_videos(candidates)), r.features(_uint8_videos(videos)), r.distance)


class MaskedL2:
    """K = L2 over the pixels of the task object's region: its first-frame mask (the renderer's, in the
    trial's scene) area-resized to the plan resolution, every pixel it touches kept, dilated by
    ``dilate`` px, the same region in every frame and channel (the paper's "Seg + L2"; it segmented the
    videos, the simulator gives the mask). What moves outside the region, the arm above all, is ignored."""

    def __init__(self, dilate: int, mask: np.ndarray | None = None):
        self.dilate, self.mask = int(dilate), mask

    def for_scene(self, scene) -> "MaskedL2":
        return MaskedL2(self.dilate, np.asarray(scene.mask, bool))

    def region(self, h: int, w: int) -> np.ndarray:
        """(h, w) bool: the object's region at a plan's resolution."""
        import cv2

        if self.mask is None:
            raise ValueError("MaskedL2 compares within a scene's object mask: call for_scene(scene) first")
        m = cv2.resize(self.mask.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA) > 0
        if self.dilate:
            k = np.ones((2 * self.dilate + 1, 2 * self.dilate + 1), np.uint8)
            m = cv2.dilate(m.astype(np.uint8), k) > 0
        if not m.any():
            raise ValueError("the scene's object mask is empty: the task object is out of view")
        return m

    def __call__(self, candidates: np.ndarray, videos: np.ndarray) -> np.ndarray:
        c, v = np.asarray(candidates), np.asarray(videos)
        if c.ndim != 5 or c.shape[2] != 3:
            raise ValueError(f"expected float videos (n, T, 3, h, w), got {c.shape}")
        m = self.region(c.shape[-2], c.shape[-1])
        return pixel_l2(c[..., m], v[..., m])


class MaskedFeatures(MaskedL2):
    """K = the encode stage's feature distance (:class:`FeatureKernel`) between videos whose pixels
    outside the task object's region (:class:`MaskedL2`'s: the first-frame mask at the plan resolution,
    dilated) are set to mid grey in every frame: the paper's "Seg + DINO" with the offline encoder.
    The PCA basis is the dataset's (fitted on whole frames); both sides are masked alike."""

    def __init__(self, retriever, dilate: int, mask: np.ndarray | None = None):
        super().__init__(dilate, mask)
        self.retriever = retriever

    def for_scene(self, scene) -> "MaskedFeatures":
        return MaskedFeatures(self.retriever, self.dilate, np.asarray(scene.mask, bool))

    def _masked(self, x: np.ndarray) -> np.ndarray:
        v = _uint8_videos(x).copy()  # (n, T, h, w, 3)
        v[:, :, ~self.region(v.shape[2], v.shape[3])] = 127
        return v

    def __call__(self, candidates: np.ndarray, videos: np.ndarray) -> np.ndarray:
        r = self.retriever
        return distances(r.features(self._masked(candidates)), r.features(self._masked(videos)), r.distance)


def make_kernel(name: str, retriever=None, weights: str | None = None, mask_dilate: int = 2):
    """The rejection kernel ``evaluate.reject_kernel`` names (see :data:`ise.params.REJECT_KERNELS`);
    ``weights``: DINOv2's (`evaluate.reject_weights`), ``retriever``: the task's, for `features`."""
    if name == "l2":
        return pixel_l2
    if name == "features":
        if retriever is None:
            raise ValueError("reject_kernel: features compares the retriever's features: pass the task's Retriever")
        return FeatureKernel(retriever)
    if name == "masked_l2":
        return MaskedL2(mask_dilate)
    if name == "masked_features":
        if retriever is None:
            raise ValueError("reject_kernel: masked_features compares the retriever's features: pass the task's Retriever")
        return MaskedFeatures(retriever, mask_dilate)
    if name == "dinov2":
        try:
            return DinoKernel(make_encoder("dinov2", weights=weights))
        except WeightsNotFoundError as e:
            raise WeightsNotFoundError(f"{e}\nThe rejection kernel's weights are `evaluate.reject_weights` "
                                       "(encode.weights are the retrieval encoder's).") from e
    raise ValueError(f"unknown reject_kernel {name!r}: l2, features, masked_l2, masked_features or dinov2")


def _uint8_videos(x) -> np.ndarray:
    """uint8 (n, T, H, W, 3) as they are; float model-space (n, T, 3, h, w) in [−1, 1] → uint8 (n, T, h, w, 3)."""
    x = np.asarray(x)
    if x.dtype == np.uint8:
        return x
    if x.ndim != 5 or x.shape[2] != 3:
        raise ValueError(f"expected float videos (n, T, 3, h, w) in [-1, 1] or uint8 (n, T, H, W, 3), got "
                         f"{x.dtype} {x.shape}")
    return np.rint((np.clip(x.astype(np.float32), -1, 1) + 1) * 127.5).astype(np.uint8).transpose(0, 1, 3, 4, 2)


def reject(candidates: np.ndarray, failed: Sequence[np.ndarray], kernel: Kernel = pixel_l2) -> tuple[int, np.ndarray]:
    """Index of argmax_i min_F K(v_i, F), and the per-candidate min distance (inf with no failed plans)."""
    if len(failed) == 0:
        return 0, np.full(len(candidates), np.inf)
    score = kernel(candidates, np.stack(failed)).min(axis=1)
    return int(np.argmax(score)), score


def attract(candidates: np.ndarray, target: np.ndarray, kernel: Kernel = pixel_l2) -> tuple[int, np.ndarray]:
    """Index of the candidate closest to ``target``, and the distances."""
    d = kernel(candidates, target[None])[:, 0]
    return int(np.argmin(d)), d
