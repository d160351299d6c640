"""The AVDC tracker: a body's mask in the real first frame → its subgoals through a plan (design §2 step 3).

The recipe of AVDC's ``get_transforms`` (design §B2.6–7, §A10), with classical flow in place of GMFlow:

1. sample points in the body's first-frame mask and lift them to 3D with the real first frame's metric
   depth and the camera matrix (:func:`ise.action.geometry.lift`);
2. per consecutive frame pair: move the points with a masked template search plus dense optical flow
   (:func:`ise.action.flow.track_points`), reject outliers by RANSAC on a 2D similarity, fit a 6-DoF
   rigid motion minimising the reprojection error, warm-started from the previous pair's motion;
3. chain the motions on the tracked point (the lifted medoid of the samples) → one subgoal per frame.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ise.action.flow import sample_points, track_points
from ise.action.geometry import apply_rigid, fit_rigid_reprojection, lift, project, ransac_similarity
from ise.params import ActionParams

__all__ = ["Track", "track_body"]


@dataclasses.dataclass
class Track:
    """A body tracked through a plan.

    Attributes:
        subgoals: (T, 3) world positions of the tracked point (the lifted medoid of the mask samples, m).
        uv: (T, 2) its pixel positions (projections of ``subgoals``).
    """

    subgoals: np.ndarray
    uv: np.ndarray


def _medoid(uv: np.ndarray, mask: np.ndarray, depth: np.ndarray, cmat: np.ndarray, radius: float = 3.0) -> np.ndarray:
    """AVDC's grasp point: the 2D medoid of the samples, lifted with the median depth of the mask
    pixels within ``radius`` px (design §B2.6: 5 px at 480×640)."""
    m = uv[int(np.argmin(np.linalg.norm(uv[:, None] - uv[None], axis=-1).sum(1)))]
    v, u = np.nonzero(mask)
    near = (u - m[0]) ** 2 + (v - m[1]) ** 2 <= radius**2
    w = float(np.median(depth[v[near], u[near]])) if near.any() else float(depth[int(m[1]), int(m[0])])
    return lift(m[None], np.array([w]), cmat)[0]


def track_body(
    plan: np.ndarray,
    depth: np.ndarray,
    mask: np.ndarray,
    cmat: np.ndarray,
    params: ActionParams,
    translation_only: bool = False,
) -> Track:
    """Track the body under ``mask`` through ``plan`` and chain its rigid motions (steps 1–3 above).

    Args:
        plan: (T, H, W, 3) uint8, frame 0 = the scene ``depth`` and ``mask`` were rendered from.
        depth: (H, W) metric depth of frame 0 along the optical axis (m).
        mask: (H, W) bool, the body's pixels in frame 0.
        cmat: (3, 4) camera matrix (``ise.envs.render.camera_matrix`` convention).
        params: tracking settings.
        translation_only: fit 3-DoF translations (the Sawyer hand never rotates: mocap orientation is fixed).
    """
    rng = np.random.default_rng(params.seed)
    uv = sample_points(mask, params.n_points, rng, params.erode)
    pts = lift(uv, depth[uv[:, 1].astype(int), uv[:, 0].astype(int)], cmat)
    s = _medoid(uv, mask, depth, cmat)
    subgoals = [s]
    xi = np.zeros(6)
    for t in range(len(plan) - 1):
        nxt, inside = track_points(plan[t], plan[t + 1], uv, method=params.flow, upsample=params.upsample,
                                   preset=params.dis_preset, search_radius=params.search_radius,
                                   margin=params.crop_margin, motion_cost=params.motion_cost,
                                   blur=params.match_blur)
        idx = np.nonzero(inside)[0]
        if len(idx) >= 3:
            idx = idx[ransac_similarity(uv[idx], nxt[idx], params.ransac_threshold, params.ransac_iters, rng)]
        m = np.eye(4)
        if len(idx) >= 3:
            fit = fit_rigid_reprojection(pts[idx], nxt[idx], cmat, x0=xi, translation_prior=params.translation_prior,
                                         translation_only=translation_only)
            xi, m = fit.params, fit.matrix
        else:  # the body left the view: hold it where it was last seen
            xi = np.zeros(6)
        pts, s = apply_rigid(m, pts), apply_rigid(m, s)
        uv = project(pts, cmat)
        subgoals.append(s)
    sg = np.array(subgoals)
    return Track(sg, project(sg, cmat))
