"""Slide brick: the guess is the brick's height on the ramp at which the hand lets go.

The brick slides without turning, in the vertical plane of the ramp, which faces the camera: it is
tracked with translations only, and each frame's tracked pixel is lifted onto that plane (a small
body's fitted depth is its weakest direction). Along the ramp (pitch 10.4°) the brick moves 5.4×
farther in x than it rises, so its x on that plane is the sensitive reading of how far it was pushed.

Two readings of the guess (the brick's window is ±5 mm of push height, so it needs about 1 mm
decoding):

- the brick's: its peak falls between frames and can only be interpolated from all 8 positions, read
  out by a linear map per timing regime (the brick peaks at frame 2–3 in a failure, 4–5 in a success);
- the hand's, more direct: once the brick passes the guess the hand retreats by a fixed step and
  holds there until the episode ends, so the last frame shows a still hand whose x is where it let
  go, 5.4 mm per mm of guess. Its chained track can be lost on the big retreat step at the
  generator's resolution, so it is used only where it agrees with the brick's reading within
  ``agree`` (5 mm, the brick's success tolerance in ``reports/calibration/summary.json``).
"""

from __future__ import annotations

import numpy as np

from ise.action.calibration import LinearReadout, Precise
from ise.action.decoder import N_PLAN_FRAMES, PlanInputs, TaskDecoder
from ise.action.flow import sample_points, track_points
from ise.action.geometry import facing_plane, ray_plane
from ise.action.track import Track, track_body
from ise.params import ActionParams


def features(x: PlanInputs, p: ActionParams) -> tuple[dict[str, float], dict[str, Track]]:
    """``x_0 … x_7``, the brick's x in each frame (pixel lifted onto the ramp's plane), and
    ``peak_frame``, the highest, which sets the regime; ``direct_x_1 … 7``, the x from frame 0
    matched straight into each frame; ``wrist_x``, ``wrist_z``, the hand's still pose in the last
    frame, on the same plane (m)."""
    plan, cmat = x.plan, x.cmat
    brick = track_body(plan, x.depth, x.mask, cmat, p, translation_only=True)
    normal = facing_plane(cmat)
    on_plane = np.array([ray_plane(uv, cmat, brick.subgoals[0], normal) for uv in brick.uv])
    feats = {"peak_frame": float(np.argmax(on_plane[:, 2]))}
    feats.update({f"x_{t}": float(v) for t, v in enumerate(on_plane[:, 0])})
    # A second, independent reading of each position: the frame-0 points matched straight into frame t
    # (no chaining, so errors do not accumulate, but the brick's shading changes along the ramp). Read
    # out together with the chained track it beats either.
    uv0 = sample_points(x.mask, p.n_points, np.random.default_rng(p.seed), p.erode)
    centre = uv0.mean(0)
    for t in range(1, len(plan)):
        nxt, _ = track_points(plan[0], plan[t], uv0, method=p.flow, upsample=p.upsample, preset=p.dis_preset,
                              search_radius=p.search_radius, margin=p.crop_margin, motion_cost=p.motion_cost,
                              blur=p.match_blur)
        at = ray_plane(centre + np.median(nxt - uv0, axis=0), cmat, brick.subgoals[0], normal)
        feats[f"direct_x_{t}"] = float(at[0])
    # The hand retreats up and back in the ramp's plane (the push keeps the hand at the brick's y).
    wrist = track_body(plan, x.depth, x.wrist_mask, cmat, p, translation_only=True)
    last = ray_plane(wrist.uv[-1], cmat, brick.subgoals[0], normal)
    feats["wrist_x"], feats["wrist_z"] = float(last[0]), float(last[2])
    return feats, {"object": brick, "wrist": wrist}


DECODER = TaskDecoder(
    task="slide_brick",
    features=features,
    readout=LinearReadout(features=tuple(f"x_{t}" for t in range(N_PLAN_FRAMES))
                          + tuple(f"direct_x_{t}" for t in range(1, N_PLAN_FRAMES)),
                          regime="peak_frame", split=4,
                          precise=Precise(features=("wrist_x", "wrist_z"), agree=0.005)),
    wrist="required",
)
