"""Training-free point tracking through a plan: a masked template search, then optical flow.

AVDC (design §B2.2) runs GMFlow/UniMatch on consecutive frames at 480×640; its weights are not
available offline, so this module uses OpenCV's classical, training-free estimators:

- ``dis``: Dense Inverse Search (Kroeger et al., ECCV 2016): coarse-to-fine patch inverse-compositional
  search plus variational refinement; ~5 ms per 256² pair on one core.
- ``farneback``: polynomial-expansion flow (Farnebäck, SCIA 2003); ~2× slower, smoother.

Why a template search first: an 8-frame plan of a 70–500-step episode moves the tracked body 15–75 px
between frames at 128², often more than the body's own size (the brick, the wrist), and the bodies are
flat-coloured. Coarse-to-fine flow then loses them: at the coarsest pyramid level a 12-px brick is one
pixel and its patches match the static background (measured on ground-truth plans: DIS and
Farneback both return ≈ 0 on a brick that moved 25 px). As in large-displacement flow (Brox & Malik,
TPAMI 2011, which seeds variational flow with descriptor matches), a sparse match seeds the dense
flow: the body's pixels in frame t, as a masked template, are searched for in frame t + 1 (sum of
squared RGB differences), frame t + 1 is shifted back by that integer displacement, and the flow
between frame t and the shifted frame recovers the sub-pixel, per-point remainder (rotation, scale).

Layout: frames (H, W, 3) uint8 RGB; points (N, 2) as (u, v) pixels, u right, v down, centres at
integers; flows (H, W, 2) float32 with ``flow[v, u] = (du, dv)``.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np

from ise.action.geometry import bilinear

__all__ = ["FlowMethod", "dense_flow", "match_translation", "sample_points", "track_points"]

FlowMethod = Literal["dis", "farneback"]

_DIS_PRESETS = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}


def _gray(frame: np.ndarray, upsample: int) -> np.ndarray:
    g = cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2GRAY)
    if upsample > 1:
        g = cv2.resize(g, None, fx=upsample, fy=upsample, interpolation=cv2.INTER_CUBIC)
    return g


def dense_flow(a: np.ndarray, b: np.ndarray, method: FlowMethod = "dis", upsample: int = 2,
               preset: str = "medium") -> np.ndarray:
    """Forward flow (H, W, 2) float32 from RGB frame ``a`` to ``b``, in input pixels.

    Args:
        a, b: (H, W, 3) uint8 RGB frames.
        method: ``dis`` or ``farneback``.
        upsample: integer factor the grayscale frames are enlarged by (bicubic) before the flow, which
            gives the patch search more pixels on small bodies (1 = none).
        preset: DIS preset (``ultrafast``, ``fast``, ``medium``); ignored by Farneback.
    """
    if upsample < 1:
        raise ValueError(f"upsample must be >= 1, got {upsample}")
    ga, gb = _gray(a, upsample), _gray(b, upsample)
    if method == "dis":
        if preset not in _DIS_PRESETS:
            raise ValueError(f"unknown DIS preset {preset!r}: choose one of {list(_DIS_PRESETS)}")
        flow = cv2.DISOpticalFlow_create(_DIS_PRESETS[preset]).calc(ga, gb, None)
    elif method == "farneback":
        flow = cv2.calcOpticalFlowFarneback(ga, gb, None, 0.5, 5, 15, 3, 5, 1.2, 0)
    else:
        raise ValueError(f"unknown flow method {method!r}: choose 'dis' or 'farneback'")
    if upsample > 1:  # back to input pixels: average each upsample × upsample block
        h, w = a.shape[:2]
        flow = cv2.resize(flow, (w, h), interpolation=cv2.INTER_AREA) / upsample
    return flow


def match_translation(a: np.ndarray, b: np.ndarray, uv: np.ndarray, radius: int, outside_cost: float = 0.5,
                      motion_cost: float = 0.3, blur: float = 1.0, min_overlap: float = 0.5) -> np.ndarray:
    """Integer displacement (du, dv) of the pixels ``uv`` of frame ``a`` that best explains frame ``b``.

    Both frames are first blurred (Gaussian, σ = ``blur`` px). The pixels under the points (rounded,
    gaps closed) form a masked template M·T (their bounding box in ``a``). It is slid over ``b`` within ``radius`` pixels of its place, also partly off the image
    (a body leaving the view stays trackable), and scored by the mean squared RGB difference (colours
    in [0, 1]), a template pixel that lands outside ``b`` costing ``outside_cost``:

        D(d) = [Σ M V_d (T − I_d)² + c Σ M (1 − V_d)] / Σ M  +  κ ‖d‖² / S²

    with V the inside-the-image indicator, I_d the image under the shifted template, S the image side
    and κ = ``motion_cost`` a weak preference for the smaller of two similar matches. (Scoring only
    the pixels inside would let a sliver of the template match a flat border region; on ground-truth
    push-bar plans c = 0.5, κ = 0.3, σ = 1 track the wrist best of c ∈ {0.03, 0.1, 0.3, 0.5, 0.7, 1},
    κ ∈ {0, 0.3, 1, 3}, σ ∈ {0, 1, 2}: mean error 1.7 px against 5.7 px unblurred, on the first, largest
    step of failed pushes; a ring of background around the template, tried too, made it worse.)
    Expanded into
    cross-correlations (``cv2.matchTemplate`` ``TM_CCORR``) of zero-padded images: Σ M V T² −
    2 Σ M T I + Σ M I². Shifts leaving less than ``min_overlap`` of the template inside are excluded.
    Returns (0, 0) when fewer than 4 points fall inside ``a``.
    """
    h, w = a.shape[:2]
    if blur > 0:  # compare shapes, not pixel detail: appearance changes as the body turns or closes
        a = cv2.GaussianBlur(a, (0, 0), blur)
        b = cv2.GaussianBlur(b, (0, 0), blur)
    p = np.round(uv).astype(int)
    p = p[(p[:, 0] >= 0) & (p[:, 0] < w) & (p[:, 1] >= 0) & (p[:, 1] < h)]
    if len(p) < 4:
        return np.zeros(2)
    u0, v0 = p.min(0)
    u1, v1 = p.max(0) + 1
    m = np.zeros((v1 - v0, u1 - u0), np.float32)
    m[p[:, 1] - v0, p[:, 0] - u0] = 1.0
    # The sampled points are a subset of the body's pixels: close the gaps between them.
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    t = a[v0:v1, u0:u1].astype(np.float32) / 255.0
    m3 = np.repeat(m[:, :, None], 3, axis=2)
    # Search window: the template's box grown by `radius`, clipped to the image grown by the box size.
    th, tw = m.shape
    wu0, wv0 = max(u0 - radius, -tw + 1), max(v0 - radius, -th + 1)
    wu1, wv1 = min(u1 + radius, w + tw - 1), min(v1 + radius, h + th - 1)
    pad_l, pad_t = max(0, -wu0), max(0, -wv0)
    pad_r, pad_b = max(0, wu1 - w), max(0, wv1 - h)
    img = cv2.copyMakeBorder(b.astype(np.float32) / 255.0, pad_t, pad_b, pad_l, pad_r, cv2.BORDER_CONSTANT, value=0)
    val = cv2.copyMakeBorder(np.ones((h, w), np.float32), pad_t, pad_b, pad_l, pad_r, cv2.BORDER_CONSTANT, value=0)
    win = (slice(wv0 + pad_t, wv1 + pad_t), slice(wu0 + pad_l, wu1 + pad_l))
    img, val = np.ascontiguousarray(img[win]), np.ascontiguousarray(val[win])
    if img.shape[0] < th or img.shape[1] < tw:
        return np.zeros(2)
    ccorr = cv2.TM_CCORR
    tt = np.ascontiguousarray((m3 * t * t).sum(axis=2))
    num = (cv2.matchTemplate(val, tt, ccorr) - 2.0 * cv2.matchTemplate(img, m3 * t, ccorr)
           + cv2.matchTemplate(img * img, m3, ccorr))
    den = cv2.matchTemplate(val, m, ccorr)
    total = float(m.sum())
    score = np.where(den >= min_overlap * total, (num + outside_cost * (total - den)) / total, np.inf)
    if motion_cost > 0:  # prefer the smaller of two similar matches: bodies move smoothly
        du = np.arange(score.shape[1]) + wu0 - u0
        dv = np.arange(score.shape[0]) + wv0 - v0
        score = score + motion_cost * (dv[:, None] ** 2 + du[None, :] ** 2) / float(max(h, w)) ** 2
    iv, iu = np.unravel_index(int(np.argmin(score)), score.shape)
    return np.array([wu0 + iu - u0, wv0 + iv - v0], dtype=float)


def track_points(
    a: np.ndarray,
    b: np.ndarray,
    uv: np.ndarray,
    *,
    method: FlowMethod = "dis",
    upsample: int = 2,
    preset: str = "medium",
    search_radius: int = 128,
    margin: int = 6,
    motion_cost: float = 0.3,
    blur: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Positions in frame ``b`` of the points ``uv`` (N, 2) of frame ``a``.

    Template search for the body's integer displacement d (skipped when ``search_radius`` is 0), then
    dense flow from ``a`` to ``b`` shifted back by d, sampled bilinearly at the points: ``uv + d + flow``.

    Returns:
        (N, 2) positions in ``b`` and (N,) bool: the point was inside ``a`` (points outside are moved
        by d only).
    """
    h, w = a.shape[:2]
    d = (match_translation(a, b, uv, search_radius, motion_cost=motion_cost, blur=blur) if search_radius > 0
         else np.zeros(2))
    inside = (uv[:, 0] >= -0.5) & (uv[:, 0] <= w - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= h - 0.5)
    if not inside.any():
        return uv + d, inside
    if np.any(d):
        shift = np.float32([[1, 0, -d[0]], [0, 1, -d[1]]])
        b = cv2.warpAffine(b, shift, (w, h), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
    # Flow on a crop around the body only: in the shifted frame the body is aligned and the
    # background is not, and over the whole frame the background's (wrong) motion would dominate
    # the coarse pyramid levels and drag the body's flow with it.
    p = np.clip(np.round(uv[inside]).astype(int), 0, [w - 1, h - 1])
    u0, v0 = np.maximum(p.min(0) - margin, 0)
    u1, v1 = np.minimum(p.max(0) + margin + 1, [w, h])
    if min(u1 - u0, v1 - v0) < 8:
        return uv + d, inside
    crop_a = np.ascontiguousarray(a[v0:v1, u0:u1])
    crop_b = np.ascontiguousarray(b[v0:v1, u0:u1])
    flow = dense_flow(crop_a, crop_b, method, upsample, preset)
    return uv + d + bilinear(flow, uv - [u0, v0]), inside


def sample_points(mask: np.ndarray, n: int, rng: np.random.Generator, erode: int = 1) -> np.ndarray:
    """Up to ``n`` distinct pixel centres (N, 2) as (u, v) inside ``mask``, drawn without replacement.

    The mask is first eroded by ``erode`` pixels where that leaves enough pixels: boundary pixels
    mix the body's depth with the background's (AVDC median-blurs its mask for the same reason).
    """
    m = mask.astype(bool)
    if erode > 0:
        kernel = np.ones((2 * erode + 1, 2 * erode + 1), np.uint8)
        eroded = cv2.erode(m.astype(np.uint8), kernel).astype(bool)
        if eroded.sum() >= max(12, int(m.sum()) // 4):
            m = eroded
    v, u = np.nonzero(m)
    if len(u) > n:
        keep = np.sort(rng.choice(len(u), size=n, replace=False))
        u, v = u[keep], v[keep]
    return np.stack([u, v], axis=1).astype(float)
