"""Turn faucet: the guess is the mode, ``open`` or ``close``, read from which way the handle's lever
moves in the plan (open turns it towards +x).

The handle's knob is round and turns in place: tracked with the lever, its many static-looking points
would outvote the lever's in RANSAC and the fit would report no turn, so only the lever is tracked. A
plan that depicts a blocked attempt shows a lever that stays put, and then the wrist, where given,
decides: where the hand went to work, beside the lever.
"""

from __future__ import annotations

import numpy as np

from ise.action.calibration import ThresholdReadout
from ise.action.decoder import PlanInputs, TaskDecoder
from ise.action.geometry import facing_plane, lift, ray_plane
from ise.action.track import Track, track_body
from ise.params import ActionParams

LEVER_MIN_RADIUS = 0.05
"""Mask pixels farther than this (m, horizontally) from the hinge form the lever that is tracked."""

READOUT = ThresholdReadout(feature="dx", motion="handle_motion", wrist="wrist_dx", still=0.02)


def lever_mask(mask: np.ndarray, depth: np.ndarray, cmat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The handle's lever: its mask pixels more than ``LEVER_MIN_RADIUS`` from the hinge, which is taken
    as the lifted mask pixel nearest the mask's 3D medoid (the knob's pixels dominate the mask); and
    the hinge (3,). The whole mask where fewer than 6 pixels are that far."""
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


def features(x: PlanInputs, p: ActionParams) -> tuple[dict[str, float], dict[str, Track]]:
    """``dx``, the lever's largest x displacement; ``handle_motion``, its largest displacement; for a
    still lever with a wrist mask, ``wrist_dx``, the wrist's x beside the hinge (m)."""
    mask, hinge = lever_mask(x.mask, x.depth, x.cmat)
    lever = track_body(x.plan, x.depth, mask, x.cmat, p)
    d = lever.subgoals - lever.subgoals[0]
    feats = {"dx": float(d[np.argmax(np.abs(d[:, 0])), 0]), "handle_motion": float(np.linalg.norm(d, axis=1).max())}
    tracks = {"object": lever}
    if x.wrist_mask is not None and feats["handle_motion"] < READOUT.still:  # only then does the wrist decide
        wrist = track_body(x.plan, x.depth, x.wrist_mask, x.cmat, p, translation_only=True)
        # Where the hand went to work, beside the lever (the side opposite the turn): its pixel in
        # frames 1–2, lifted onto the vertical plane through the hinge that faces the camera (a small
        # patch's fitted depth is unreliable, its pixel is not). Later frames of a blocked attempt
        # are worse: the hand tilts as it presses on the stuck lever, and its body drifts back.
        normal = facing_plane(x.cmat)
        feats["wrist_dx"] = float(np.mean([ray_plane(wrist.uv[k], x.cmat, hinge, normal)[0] - hinge[0] for k in (1, 2)]))
        tracks["wrist"] = wrist
    return feats, tracks


DECODER = TaskDecoder(task="turn_faucet", features=features, readout=READOUT, wrist="fallback")
