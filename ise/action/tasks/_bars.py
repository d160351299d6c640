"""Push bar and pick bar: where the hand meets the bar, read at the moment of contact.

The bar's own motion does not tell where it was pushed or grasped: the wrist does, relative to the
bar's visible centre, at the moment of contact, which the bar's first motion marks. Both bars track
the bar (6-DoF) and the wrist (translations) and read the wrist's offset along the bar's axis at the
contact frame k: the last frame before the bar has moved ``MOVE_EPS`` from where frame 1 shows it
(:func:`contact_frame`), at least frame 1. A small
patch's fitted depth is its weakest direction, so the wrist's pixel is lifted onto the bar's vertical
plane instead (at contact the wrist is at the bar).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ise.action.decoder import PlanInputs
from ise.action.geometry import lift, ray_plane
from ise.action.track import Track, track_body
from ise.params import ActionParams

MOVE_EPS = 0.01
"""The bar has "moved" once its tracked point is this far (m) from where frame 1 shows it."""


@dataclasses.dataclass(frozen=True)
class Contact:
    """Where the wrist meets the bar (world frame, m).

    Attributes:
        frame: the contact frame k.
        offset: the wrist's offset from the bar's visible centre along the bar's axis at frame k.
        centre: (3,) the bar's visible centre in frame 0.
        axis: (3,) the bar's unit axis (+x-ish).
        wrist_uv: (2,) the wrist's pixel at frame k.
        tracks: ``object`` (the bar) and ``wrist``.
    """

    frame: int
    offset: float
    centre: np.ndarray
    axis: np.ndarray
    wrist_uv: np.ndarray
    tracks: dict[str, Track]


def bar_pose(mask: np.ndarray, depth: np.ndarray, cmat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bar's visible centre and unit axis (+x-ish) from its first-frame mask lifted to 3D: the
    principal axis of the points, and the midpoint of their 1–99 % extent along it."""
    v, u = np.nonzero(mask)
    pts = lift(np.stack([u, v], axis=1).astype(float), depth[v, u], cmat)
    c = pts.mean(0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    axis = vt[0] * (1.0 if vt[0][0] >= 0 else -1.0)
    lo, hi = np.percentile((pts - c) @ axis, [1, 99])
    return c + axis * 0.5 * (lo + hi), axis


def contact_frame(subgoals: np.ndarray, reference: int = 1) -> int:
    """The contact frame k of the bar's tracked points (T, 3): the last frame before the bar is
    ``MOVE_EPS`` from where frame ``reference`` shows it, at least frame 1 (T − 1 if it never moves).

    Frame 1, not 0: in a generated plan frame 0 is the real scene and frames 1.. are the generator's,
    whose bar can sit a pixel of the generator's (1–2 cm at 32²) off the real one before anything
    moved; measured from frame 0 (``reference=0``, the rule before) that offset read as contact at
    frame 1 in 30 of 30 held-out push plans (`benchmarks/plan_decoding.py`). On the dataset's real
    videos the two readings agree: in 119 of 120 push and pick episodes (60 each, successes and
    failures, native 128²).
    """
    moved = np.linalg.norm(subgoals - subgoals[reference], axis=1) > MOVE_EPS
    moved[: reference + 1] = False
    first = int(np.argmax(moved)) if moved.any() else len(subgoals)
    return max(first - 1, 1)


def read_contact(x: PlanInputs, p: ActionParams) -> Contact:
    """Track the bar and the wrist through the plan and read where they meet."""
    bar = track_body(x.plan, x.depth, x.mask, x.cmat, p)
    wrist = track_body(x.plan, x.depth, x.wrist_mask, x.cmat, p, translation_only=True)
    centre, axis = bar_pose(x.mask, x.depth, x.cmat)
    k = contact_frame(bar.subgoals)
    normal = np.cross(axis, [0.0, 0.0, 1.0])
    at = ray_plane(wrist.uv[k], x.cmat, centre, normal / np.linalg.norm(normal))
    return Contact(k, float((at - centre) @ axis), centre, axis, wrist.uv[k], {"object": bar, "wrist": wrist})
