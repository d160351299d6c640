"""Plan video → tracked bodies → 3D subgoals → the task's policy parameter (SPEC §2 step 3).

The AVDC recipe (REFERENCE B§2, A§10), with classical flow in place of GMFlow:

1. sample points in the tracked body's first-frame mask and lift them to 3D with the real first
   frame's metric depth and the camera matrix (:func:`ise.action.geometry.lift`);
2. per consecutive frame pair: move the points with a masked template search plus dense optical flow
   (:func:`ise.action.flow.track_points`), reject outliers by RANSAC on a 2D similarity, fit a 6-DoF
   rigid motion minimising the reprojection error, warm-started from the previous pair's motion;
3. chain the motions on the tracked point (the lifted medoid of the samples) → 8 subgoals;
4. read the task's policy parameter off the subgoals with a mapping *calibrated on ground-truth
   videos* (``stages/action.py --fit`` → ``ise/action/calibration.json``), never with an assumed sign.

What is tracked (``TRACKED``): the bar *and* the robot wrist for the bars (the bar's own motion does
not tell where it was pushed or grasped: the wrist does, relative to the bar's visible centre, at
the moment of contact, which the bar's first motion marks); the brick and the wrist for the brick
(the hand holds still after letting go, which reads the push height more directly than the brick's
peak, which falls between frames); the lid or handle otherwise, with the wrist as a fallback for box
and faucet when the lid or handle does not move (a plan that depicts a blocked attempt).

Features per task (world frame, m):

- bars: ``offset``, the wrist's offset from the bar's visible centre along the bar's axis, at the
  contact frame k (the last frame before the bar has moved ``MOVE_EPS``, at least frame 1). A small
  patch's fitted depth is its weakest direction, so the wrist's pixel is lifted onto the bar's
  vertical plane instead (at contact the wrist is at the bar). Push bar also reads
  ``approach_cos``, the cosine between the bar's axis and the line from the contact point to the
  goal disk, along which the controller approaches, and where in the view the contact happens
  (``bar_x``, ``bar_y``, ``wrist_u``, ``wrist_v``: the lifting's parallax depends on it).
- slide brick: the guess is the brick's height at which the hand lets go. ``x_0 … x_7`` and
  ``height_0 … height_7``, the brick's position in each frame (pixel lifted onto the ramp's vertical
  plane; ``peak_frame``, the highest), ``direct_x_1 … 7``, the x from frame 0 matched straight into
  each frame; and ``wrist_x`` / ``wrist_z``, where the hand holds still in the last frame after its
  fixed retreat from the release point (see ``CONTINUOUS_MODELS`` for how the two readings are
  combined).
- open box: ``lift_score`` = the lid's largest rise − its largest slide along −y; ``lid_motion``;
  ``wrist_lift_score`` (the wrist's, at the last frame) for plans whose lid stays put.
- turn faucet: ``dx``, the largest x displacement of the handle's lever (open turns it towards +x);
  ``handle_motion``; ``wrist_dx``, where the hand went to work beside the lever, for blocked plans.

Every mapping from these features to a guess, and every sign, is fitted on ground-truth videos.

Layout (STYLE rule 7): a plan is uint8 (T = 8, H, W, 3), frame 0 = the current scene; the dataset's
16 stored frames are subsampled with ``ise.encoders.subsample_indices(16, 8)``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from ise.action.flow import sample_points, track_points
from ise.action.geometry import apply_rigid, fit_rigid_reprojection, lift, project, ransac_similarity, ray_plane
from ise.envs.spec import get_spec
from ise.params import ActionParams

log = logging.getLogger(__name__)

__all__ = [
    "CALIBRATION_PATH",
    "N_PLAN_FRAMES",
    "TRACKED",
    "Decoded",
    "Track",
    "apply_calibration",
    "decode_plan",
    "extract_features",
    "fit_calibration",
    "load_calibration",
    "track_body",
]

N_PLAN_FRAMES = 8
"""Frames of a plan: the current scene plus 7 generated frames (SPEC §4)."""

TRACKED: dict[str, tuple[str, ...]] = {
    "push_bar": ("object", "wrist"),
    "pick_bar": ("object", "wrist"),
    "slide_brick": ("object", "wrist"),
    "open_box": ("object", "wrist"),
    "turn_faucet": ("object", "wrist"),
}
"""Segmentation targets (``env.observe(target)["mask"]``) each task's decoder uses; the first is
``decode_plan``'s ``mask``; ``wrist`` is its ``wrist_mask`` (required for the bars and the brick,
optional fallback for box and faucet)."""

CALIBRATION_PATH = Path(__file__).with_name("calibration.json")
"""Committed calibration constants, written by ``stages/action.py --fit``."""

MOVE_EPS = 0.01
"""Bars: the bar has "moved" once its tracked point is this far (m) from where it started."""
STILL_EPS = 0.02
"""Box, faucet: the lid or the handle's lever "did not move" below this subgoal displacement (m); the
wrist then decides."""
MIN_MASK_PIXELS = 4
WRIST_REQUIRED = ("push_bar", "pick_bar", "slide_brick")
"""Tasks whose decoder always reads the wrist (box and faucet only fall back on it)."""


# --- tracking --------------------------------------------------------------------------------------


@dataclasses.dataclass
class Track:
    """A body tracked through a plan (AVDC ``get_transforms``, REFERENCE B§2.6–7).

    Attributes:
        subgoals: (T, 3) world positions of the tracked point (the lifted medoid of the mask samples).
        uv: (T, 2) its pixel positions (projections of ``subgoals``).
        transforms: (T − 1, 4, 4) frame-to-frame rigid motions (world frame).
        rotation: (T, 3) rotation vector of the accumulated motion from frame 0 (rad, world axes).
        visible: (T,) share of the tracked points inside the image.
        inliers: (T − 1,) RANSAC inliers per frame pair.
        rms_px: (T − 1,) reprojection RMS of each rigid fit (pixels).
    """

    subgoals: np.ndarray
    uv: np.ndarray
    transforms: np.ndarray
    rotation: np.ndarray
    visible: np.ndarray
    inliers: np.ndarray
    rms_px: np.ndarray


def _medoid(uv: np.ndarray, mask: np.ndarray, depth: np.ndarray, cmat: np.ndarray, radius: float = 3.0) -> np.ndarray:
    """AVDC's grasp point: the 2D medoid of the samples, lifted with the median depth of the mask
    pixels within ``radius`` px (REFERENCE B§2.6: 5 px at 480×640)."""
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
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(params.seed)
    h, w = depth.shape
    uv = sample_points(mask, params.n_points, rng, params.erode)
    pts = lift(uv, depth[uv[:, 1].astype(int), uv[:, 0].astype(int)], cmat)
    s = _medoid(uv, mask, depth, cmat)
    subgoals, visible, inliers, rms, mats, rots = [s], [1.0], [], [], [], [np.zeros(3)]
    acc = Rotation.identity()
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
            rms.append(fit.rms_px)
        else:  # the body left the view: hold it where it was last seen
            xi = np.zeros(6)
            rms.append(float("nan"))
        inliers.append(len(idx))
        mats.append(m)
        pts, s = apply_rigid(m, pts), apply_rigid(m, s)
        acc = Rotation.from_matrix(m[:3, :3]) * acc
        rots.append(acc.as_rotvec())
        uv = project(pts, cmat)
        visible.append(float(np.mean((uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1))))
        subgoals.append(s)
    sg = np.array(subgoals)
    return Track(sg, project(sg, cmat), np.array(mats).reshape(-1, 4, 4), np.array(rots), np.array(visible),
                 np.array(inliers), np.array(rms))


# --- per-task features -----------------------------------------------------------------------------


def _bar_pose(mask: np.ndarray, depth: np.ndarray, cmat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bar's visible centre and unit axis (+x-ish) from its first-frame mask lifted to 3D: the
    principal axis of the points, and the midpoint of their 1–99 % extent along it."""
    v, u = np.nonzero(mask)
    pts = lift(np.stack([u, v], axis=1).astype(float), depth[v, u], cmat)
    c = pts.mean(0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    axis = vt[0] * (1.0 if vt[0][0] >= 0 else -1.0)
    lo, hi = np.percentile((pts - c) @ axis, [1, 99])
    return c + axis * 0.5 * (lo + hi), axis


def _bar_features(plan, depth, mask, wrist_mask, cmat, p, goal=None) -> tuple[dict[str, float], dict[str, Any]]:
    bar = track_body(plan, depth, mask, cmat, p)
    wrist = track_body(plan, depth, wrist_mask, cmat, p, translation_only=True)
    centre, axis = _bar_pose(mask, depth, cmat)
    moved = np.linalg.norm(bar.subgoals - bar.subgoals[0], axis=1) > MOVE_EPS
    first = int(np.argmax(moved)) if moved.any() else len(plan)
    k = max(first - 1, 1)
    normal = np.cross(axis, [0.0, 0.0, 1.0])
    at = ray_plane(wrist.uv[k], cmat, centre, normal / np.linalg.norm(normal))
    feats = {"offset": float((at - centre) @ axis), "contact_frame": float(k),
             # where in the view this happens: the lifting onto the bar's plane has a parallax error
             # that depends on it (the wrist's tracked point sits above and behind the fingertips)
             "bar_x": float(centre[0]), "bar_y": float(centre[1]),
             "wrist_u": float(wrist.uv[k][0]), "wrist_v": float(wrist.uv[k][1])}
    if goal is not None:
        # The push controller approaches along the line from the contact point to the goal, not
        # perpendicular to the bar: at frame k, still short of the bar, the wrist's position along the
        # bar is off the contact point by (distance left) × cos(approach, bar axis).
        contact = centre + feats["offset"] * axis
        d = np.asarray(goal, dtype=float)[:2] - contact[:2]
        feats["approach_cos"] = float(d @ axis[:2] / max(np.linalg.norm(d), 1e-9))
    return feats, {"object": bar, "wrist": wrist, "contact_frame": k, "bar_centre": centre, "bar_axis": axis}


def _facing_plane(cmat: np.ndarray) -> np.ndarray:
    """Unit normal of the vertical planes that face the camera: the optical axis made horizontal."""
    n = np.array([cmat[2, 0], cmat[2, 1], 0.0])
    return n / np.linalg.norm(n)


def _brick_features(plan, depth, mask, wrist_mask, cmat, p, goal=None):
    # The brick slides without turning, in the vertical plane of the ramp, which faces the camera:
    # fit translations only, and lift each frame's tracked pixel onto that plane (a small body's fitted
    # depth is its weakest direction). Along the ramp (pitch 10.4°) the brick moves 5.4× farther in x
    # than it rises, so its x on that plane is the sensitive reading of how far it was pushed.
    brick = track_body(plan, depth, mask, cmat, p, translation_only=True)
    normal = _facing_plane(cmat)
    on_plane = np.array([ray_plane(uv, cmat, brick.subgoals[0], normal) for uv in brick.uv])
    z = on_plane[:, 2]
    feats = {"peak_frame": float(np.argmax(z))}
    feats.update({f"height_{t}": float(h) for t, h in enumerate(z)})
    feats.update({f"x_{t}": float(x) for t, x in enumerate(on_plane[:, 0])})
    # A second, independent reading of each position: the frame-0 points matched straight into frame t
    # (no chaining, so errors do not accumulate, but the brick's shading changes along the ramp). Read
    # out together with the chained track it beats either.
    uv0 = sample_points(mask, p.n_points, np.random.default_rng(p.seed), p.erode)
    centre = uv0.mean(0)
    for t in range(1, len(plan)):
        nxt, _ = track_points(plan[0], plan[t], uv0, method=p.flow, upsample=p.upsample, preset=p.dis_preset,
                              search_radius=p.search_radius, margin=p.crop_margin, motion_cost=p.motion_cost,
                              blur=p.match_blur)
        at = ray_plane(centre + np.median(nxt - uv0, axis=0), cmat, brick.subgoals[0], normal)
        feats[f"direct_x_{t}"] = float(at[0])
    # The hand: once the brick passes the guess it retreats by a fixed step and holds there (up and
    # back, in the ramp's plane: the push keeps the hand at the brick's y) until the episode ends, so
    # the last frame shows a still hand whose x is where it let go, 5.4 mm per mm of guess. The brick's
    # peak, in contrast, falls between frames and must be interpolated.
    wrist = track_body(plan, depth, wrist_mask, cmat, p, translation_only=True)
    last = ray_plane(wrist.uv[-1], cmat, brick.subgoals[0], normal)
    feats["wrist_x"], feats["wrist_z"] = float(last[0]), float(last[2])
    return feats, {"object": brick, "wrist": wrist}


def _box_features(plan, depth, mask, wrist_mask, cmat, p, goal=None):
    lid = track_body(plan, depth, mask, cmat, p)
    d = lid.subgoals - lid.subgoals[0]
    feats = {"lift_score": float(d[:, 2].max() - (-d[:, 1]).max()), "lid_motion": float(np.linalg.norm(d, axis=1).max())}
    tracks = {"object": lid}
    if wrist_mask is not None and feats["lid_motion"] < STILL_EPS:  # only then does the wrist decide
        wrist = track_body(plan, depth, wrist_mask, cmat, p, translation_only=True)
        dw = wrist.subgoals - wrist.subgoals[0]
        feats["wrist_lift_score"] = float(dw[-1, 2] - (-dw[-1, 1]))
        tracks["wrist"] = wrist
    return feats, tracks


LEVER_MIN_RADIUS = 0.05
"""Faucet: mask pixels farther than this (m, horizontally) from the hinge form the lever that is tracked."""


def _lever_mask(mask: np.ndarray, depth: np.ndarray, cmat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The handle's lever: its mask pixels more than ``LEVER_MIN_RADIUS`` from the hinge, which is taken
    as the lifted mask pixel nearest the mask's 3D medoid (the knob's pixels dominate the mask). The
    knob is round and turns in place: tracked with the lever, its many static-looking points would
    outvote the lever's in RANSAC and the fit would report no turn."""
    v, u = np.nonzero(mask)
    pts = lift(np.stack([u, v], axis=1).astype(float), depth[v, u], cmat)
    sub = pts[:: max(1, len(pts) // 300)]
    hinge = sub[int(np.argmin(np.linalg.norm(sub[:, None, :2] - sub[None, :, :2], axis=-1).sum(1)))]
    far = np.linalg.norm(pts[:, :2] - hinge[:2], axis=1) > LEVER_MIN_RADIUS
    if far.sum() < 6:
        return mask, hinge
    lever = np.zeros_like(mask)
    lever[v[far], u[far]] = True
    return lever, hinge


def _faucet_features(plan, depth, mask, wrist_mask, cmat, p, goal=None):
    lever_mask, hinge = _lever_mask(mask, depth, cmat)
    lever = track_body(plan, depth, lever_mask, cmat, p)
    d = lever.subgoals - lever.subgoals[0]
    turn = lever.rotation[:, 2]
    feats = {"turn": float(turn[np.argmax(np.abs(turn))]), "dx": float(d[np.argmax(np.abs(d[:, 0])), 0]),
             "handle_motion": float(np.linalg.norm(d, axis=1).max())}
    tracks = {"object": lever}
    if wrist_mask is not None and feats["handle_motion"] < STILL_EPS:  # only then does the wrist decide
        wrist = track_body(plan, depth, wrist_mask, cmat, p, translation_only=True)
        # Where the hand went to work, beside the lever (the side opposite the turn): its pixel in
        # frames 1–2, lifted onto the vertical plane through the hinge that faces the camera (a small
        # patch's fitted depth is unreliable, its pixel is not). Later frames of a blocked attempt
        # are worse: the hand tilts as it presses on the stuck lever, and its body drifts back.
        axis = _facing_plane(cmat)
        feats["wrist_dx"] = float(np.mean([ray_plane(wrist.uv[k], cmat, hinge, axis)[0] - hinge[0] for k in (1, 2)]))
        tracks["wrist"] = wrist
    return feats, tracks


_FEATURES = {
    "push_bar": _bar_features,
    "pick_bar": _bar_features,
    "slide_brick": _brick_features,
    "open_box": _box_features,
    "turn_faucet": _faucet_features,
}


# --- input checks ----------------------------------------------------------------------------------


def _check_inputs(task, plan, depth, mask, cmat, wrist_mask, goal=None):
    get_spec(task)  # unknown task → ValueError listing the tasks
    plan = np.asarray(plan)
    if plan.dtype != np.uint8 or plan.ndim != 4 or plan.shape[-1] != 3:
        raise ValueError(f"plan must be uint8 (T, H, W, 3) RGB frames, got {plan.dtype} {plan.shape}")
    if plan.shape[0] != N_PLAN_FRAMES:
        raise ValueError(f"plan must have {N_PLAN_FRAMES} frames (the current scene + 7), got {plan.shape[0]}; "
                         f"subsample longer videos with ise.encoders.subsample_indices(len(video), {N_PLAN_FRAMES})")
    hw = plan.shape[1:3]
    depth = np.asarray(depth, dtype=float)
    if depth.shape != hw:
        raise ValueError(f"depth must be (H, W) = {hw} like the plan's frames, got {depth.shape}")
    if not np.all(np.isfinite(depth)) or depth.min() <= 0:
        raise ValueError("depth must be finite and positive (metric depth along the optical axis, m)")
    cmat = np.asarray(cmat, dtype=float)
    if cmat.shape != (3, 4) or not np.all(np.isfinite(cmat)):
        raise ValueError(f"cmat must be a finite (3, 4) camera matrix, got shape {cmat.shape}")
    masks = {"mask": mask}
    if wrist_mask is not None:
        masks["wrist_mask"] = wrist_mask
    elif task in WRIST_REQUIRED:
        raise ValueError(f"task {task!r} tracks the robot wrist: pass wrist_mask=env.observe('wrist')['mask']")
    if task == "push_bar":
        if goal is None:
            raise ValueError("task 'push_bar' reads the approach towards the goal disk: pass "
                             "goal=env.visible_state()['goal']")
        goal = np.asarray(goal, dtype=float)
        if goal.shape != (3,) or not np.all(np.isfinite(goal)):
            raise ValueError(f"goal must be a finite (3,) world position (m), got shape {goal.shape}")
    out = {}
    for name, m in masks.items():
        m = np.asarray(m)
        if m.shape != hw:
            raise ValueError(f"{name} must be (H, W) = {hw} like the plan's frames, got {m.shape}")
        if m.dtype != bool:
            raise ValueError(f"{name} must be a bool array, got {m.dtype}")
        if m.sum() < MIN_MASK_PIXELS:
            raise ValueError(f"{name} is empty ({int(m.sum())} pixels): the tracked body is not visible in the "
                             f"first frame (need ≥ {MIN_MASK_PIXELS} pixels)")
        out[name] = m
    return plan, depth, out["mask"], cmat, out.get("wrist_mask"), goal


# --- calibration -----------------------------------------------------------------------------------


def load_calibration(path: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """The calibration constants per task (default: the committed ``ise/action/calibration.json``)."""
    path = CALIBRATION_PATH if path is None else Path(path)
    if not path.exists():
        raise FileNotFoundError(f"action calibration {path} is missing: run `python stages/action.py --fit`")
    return json.loads(path.read_text())["tasks"]


def _discrete_rule(feature: str, values: np.ndarray, labels: np.ndarray, modes: tuple[str, str]) -> dict[str, Any]:
    """The threshold and orientation that classify ``labels`` from ``values`` best on the data:
    the midpoint between consecutive sorted values with the fewest errors, either orientation."""
    order = np.argsort(values)
    v, y = values[order], labels[order]
    cuts = np.concatenate([[v[0] - 1.0], 0.5 * (v[1:] + v[:-1]), [v[-1] + 1.0]])
    best = None
    for above in modes:
        below = modes[1] if above == modes[0] else modes[0]
        for c in cuts:
            acc = float(np.mean(np.where(values > c, above, below) == labels))
            if best is None or acc > best[0] + 1e-12 or (abs(acc - best[0]) < 1e-12 and abs(c) < abs(best[1])):
                best = (acc, float(c), above, below)
    return {"feature": feature, "threshold": best[1], "above": best[2], "below": best[3], "train_accuracy": best[0]}


CONTINUOUS_MODELS: dict[str, dict[str, Any]] = {
    "push_bar": {"features": ["offset", "approach_cos", "bar_x", "bar_y", "wrist_u", "wrist_v"],
                 "regime": "contact_frame", "split": 2},
    "pick_bar": {"features": ["offset"], "regime": "contact_frame", "split": 2},
    "slide_brick": {"features": [f"x_{t}" for t in range(N_PLAN_FRAMES)]
                    + [f"direct_x_{t}" for t in range(1, N_PLAN_FRAMES)], "regime": "peak_frame", "split": 4,
                    "precise": {"features": ["wrist_x", "wrist_z"], "agree": 0.005}},
}
"""Continuous tasks: the features a linear map reads the guess from, and the observable that splits
the plans into two timing regimes with one map each (``late``: regime feature ≥ split, else
``early``). Frames are spaced evenly over an episode, and a failed attempt runs the full 500 steps
while a success stops early (≈ 70–280 steps), so the same event lands on different frames: the bar
is first moved by frame 1 in a failure and by frames 3–5 in a success; the brick peaks at frame 2–3
or 4–5. Fitting one line across both regimes biases the rarer one (measured on push bar, 240 videos:
11 mm against 5 mm mean error on successes).

``precise`` (slide brick): a second map, fitted on all videos, from features that read the guess more
directly, used whenever it agrees with the first within ``agree`` (m; 5 mm is the brick's success
tolerance in ``reports/calibration/summary.json``), the first one otherwise. The brick's window is
±5 mm of push height, so it needs about 1 mm decoding. Its peak falls between frames and can only be
interpolated from all 8 positions (their x, along which the ramp moves the brick 5.4× farther than it
rises: 0.67 mm mean error on the 209 success videos, 1.96 mm with the heights); the hand's still
pose in the last frame reads 0.37 mm. At the generator's 32² the hand's chained track is lost on its
big retreat step in about 1 video in 4 (5.5 mm), the brick's in fewer (1.8 mm): agreeing, they read
1.4 mm."""


def _lstsq(x: np.ndarray, y: np.ndarray) -> dict[str, Any]:
    a = np.column_stack([x, np.ones(len(x))])
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    return {"coef": [float(c) for c in coef[:-1]], "intercept": float(coef[-1]),
            "train_mae": float(np.abs(a @ coef - y).mean()), "n_train": int(len(y))}


def fit_calibration(task: str, features: list[dict[str, float]], guesses: list) -> dict[str, Any]:
    """Fit the feature → guess mapping of ``task`` on ground-truth videos (their features and the
    guesses that produced them).

    Continuous tasks: per timing regime (``CONTINUOUS_MODELS``), a least-squares linear map from the
    features to the guess; a regime with fewer training videos than coefficients + 2 borrows the map
    fitted on all videos; where the task has a ``precise`` read-out, its map too (on all videos). Discrete tasks: a threshold on the object's feature and which mode lies above
    it (a sign is measured, never assumed), fitted on the videos where the object moved; for box and
    faucet a second threshold on the wrist's feature, for plans where it stayed still.
    """
    spec = get_spec(task)
    if spec.continuous:
        model = CONTINUOUS_MODELS[task]
        x = np.array([[f[n] for n in model["features"]] for f in features], dtype=float)
        y = np.array(guesses, dtype=float)
        regime = np.array([f[model["regime"]] >= model["split"] for f in features])
        out = {"features": model["features"], "regime": model["regime"], "split": model["split"]}
        pooled = _lstsq(x, y)
        for name, sel in (("late", regime), ("early", ~regime)):
            out[name] = _lstsq(x[sel], y[sel]) if sel.sum() >= x.shape[1] + 3 else {**pooled, "pooled": True}
        if "precise" in model:
            xp = np.array([[f[n] for n in model["precise"]["features"]] for f in features], dtype=float)
            out["precise"] = {**model["precise"], **_lstsq(xp, y)}
        return out
    labels = np.array(guesses)
    name, motion, wrist = DISCRETE_FEATURES[task]
    moving = np.array([f[motion] >= STILL_EPS for f in features])
    values = np.array([f[name] for f in features])
    sel = moving if moving.sum() >= 2 else np.ones(len(features), bool)
    rule = _discrete_rule(name, values[sel], labels[sel], spec.modes)
    rule["n_train"] = int(sel.sum())
    still = ~moving & np.array([wrist in f for f in features])
    if still.sum() >= 2:
        w = _discrete_rule(wrist, np.array([f[wrist] for f, s in zip(features, still) if s]), labels[still], spec.modes)
        w["n_train"] = int(still.sum())
        rule["still"] = w
    return rule


DISCRETE_FEATURES = {
    "open_box": ("lift_score", "lid_motion", "wrist_lift_score"),
    "turn_faucet": ("dx", "handle_motion", "wrist_dx"),
}
"""Discrete tasks: (object feature, object-motion feature, wrist feature used when the object is still)."""


def _linear(m: dict[str, Any], features: dict[str, float], names: list[str]) -> float:
    return float(np.dot(m["coef"], [features[n] for n in names]) + m["intercept"])


def apply_calibration(task: str, features: dict[str, float], calib: dict[str, Any]) -> float | str:
    """The guess the calibrated mapping gives for one plan's features (continuous guesses are clipped
    to the task's guess range)."""
    spec = get_spec(task)
    if spec.continuous:
        m = calib["late"] if features[calib["regime"]] >= calib["split"] else calib["early"]
        guess = _linear(m, features, calib["features"])
        if "precise" in calib:
            precise = _linear(calib["precise"], features, calib["precise"]["features"])
            if abs(precise - guess) <= calib["precise"]["agree"]:
                guess = precise
        return float(np.clip(guess, spec.guess_low, spec.guess_high))
    _, motion, _ = DISCRETE_FEATURES[task]
    rule = calib
    if features.get(motion, np.inf) < STILL_EPS and "still" in calib and calib["still"]["feature"] in features:
        rule = calib["still"]
    return rule["above"] if features[rule["feature"]] > rule["threshold"] else rule["below"]


# --- entry point -----------------------------------------------------------------------------------


@dataclasses.dataclass
class Decoded:
    """What the Action Module read off a plan.

    Attributes:
        task: the task.
        guess: the policy parameter (float for the continuous tasks, mode name otherwise), ready for
            ``ise.envs.make_policy(task, guess)``.
        features: the calibrated features and diagnostics (``contact_frame`` etc.).
        subgoals: (8, 3) subgoals of the tracked object (world, m).
        wrist_subgoals: (8, 3) subgoals of the wrist, or None where it was not tracked.
        seconds: wall-clock seconds: ``track`` (flow + fits) and ``total``.
    """

    task: str
    guess: float | str
    features: dict[str, float]
    subgoals: np.ndarray
    wrist_subgoals: np.ndarray | None
    seconds: dict[str, float]


def extract_features(
    task: str,
    plan: np.ndarray,
    depth: np.ndarray,
    mask: np.ndarray,
    cmat: np.ndarray,
    *,
    wrist_mask: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    params: ActionParams | None = None,
) -> tuple[dict[str, float], dict[str, Any]]:
    """Steps 1–3 and the task's features, without the calibrated mapping (what ``--fit`` fits on).

    Same arguments as :func:`decode_plan`. Returns the features and the tracks (``object``, ``wrist``).
    """
    plan, depth, mask, cmat, wrist_mask, goal = _check_inputs(task, plan, depth, mask, cmat, wrist_mask, goal)
    return _FEATURES[task](plan, depth, mask, wrist_mask, cmat, params or ActionParams(), goal)


def decode_plan(
    task: str,
    plan: np.ndarray,
    depth: np.ndarray,
    mask: np.ndarray,
    cmat: np.ndarray,
    *,
    wrist_mask: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    params: ActionParams | None = None,
    calibration: dict[str, dict[str, Any]] | None = None,
) -> Decoded:
    """Decode the policy parameter a plan depicts.

    Args:
        task: one of ``ise.constants.TASKS``.
        plan: uint8 (8, H, W, 3), frames evenly spaced over the planned episode, frame 0 = the current scene.
        depth: (H, W) metric depth of the *real* current scene (``env.observe()["depth"]``), never the plan's.
        mask: (H, W) bool segmentation of the task's object in the real current scene
            (``env.observe("object")["mask"]``: bar, brick, lid or faucet handle).
        cmat: (3, 4) camera matrix of the real scene (``env.observe()["cmat"]``).
        wrist_mask: (H, W) bool segmentation of the robot wrist (``env.observe("wrist")["mask"]``):
            required for push_bar, pick_bar and slide_brick; optional for open_box and turn_faucet (used
            when the lid or handle does not move).
        goal: (3,) world position of the push-bar goal disk (``env.visible_state()["goal"]``, what the
            scripted controller pushes towards): required for push_bar, ignored otherwise.
        params: tracking settings (default: ``ActionParams()``, the params.yaml defaults).
        calibration: constants per task (default: :func:`load_calibration`).

    Raises:
        ValueError: unknown task; plan not uint8 with 8 frames of shape (H, W, 3); depth, mask or
            camera matrix of the wrong shape or invalid; an empty mask; a bar or brick task without wrist_mask;
            push_bar without goal.
    """
    t0 = time.perf_counter()
    feats, tracks = extract_features(task, plan, depth, mask, cmat, wrist_mask=wrist_mask, goal=goal, params=params)
    t1 = time.perf_counter()
    calib = (load_calibration() if calibration is None else calibration)
    if task not in calib:
        raise ValueError(f"no action calibration for task {task!r}: run `python stages/action.py --fit`")
    guess = apply_calibration(task, feats, calib[task])
    wrist = tracks.get("wrist")
    return Decoded(task, guess, feats, tracks["object"].subgoals,
                   None if wrist is None else wrist.subgoals,
                   {"track": t1 - t0, "total": time.perf_counter() - t0})
