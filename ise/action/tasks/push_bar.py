"""Push bar: the guess is where along the bar the hand pushes it (``_bars``: the wrist's offset from
the bar's visible centre at contact), corrected for the direction of the approach and for where in the
view the contact happens, read with one linear map per timing regime."""

from __future__ import annotations

import numpy as np

from ise.action.calibration import LinearReadout
from ise.action.decoder import PlanInputs, TaskDecoder
from ise.action.tasks._bars import read_contact
from ise.action.track import Track
from ise.params import ActionParams


def features(x: PlanInputs, p: ActionParams) -> tuple[dict[str, float], dict[str, Track]]:
    """``offset`` (m) and ``contact_frame`` as for pick bar; ``approach_cos``, the cosine between the
    bar's axis and the line from the contact point to the goal disk; and ``bar_x``, ``bar_y``,
    ``wrist_u``, ``wrist_v``, where in the view the contact happens."""
    c = read_contact(x, p)
    feats = {"offset": c.offset, "contact_frame": float(c.frame),
             # where in the view this happens: the lifting onto the bar's plane has a parallax error
             # that depends on it (the wrist's tracked point sits above and behind the fingertips)
             "bar_x": float(c.centre[0]), "bar_y": float(c.centre[1]),
             "wrist_u": float(c.wrist_uv[0]), "wrist_v": float(c.wrist_uv[1])}
    # The push controller approaches along the line from the contact point to the goal, not
    # perpendicular to the bar: at frame k, still short of the bar, the wrist's position along the
    # bar is off the contact point by (distance left) × cos(approach, bar axis).
    contact = c.centre + feats["offset"] * c.axis
    d = x.goal[:2] - contact[:2]
    feats["approach_cos"] = float(d @ c.axis[:2] / max(np.linalg.norm(d), 1e-9))
    return feats, c.tracks


DECODER = TaskDecoder(
    task="push_bar",
    features=features,
    readout=LinearReadout(features=("offset", "approach_cos", "bar_x", "bar_y", "wrist_u", "wrist_v"),
                          regime="contact_frame", split=2),
    wrist="required",
    goal="reads the approach towards the goal disk",
)
