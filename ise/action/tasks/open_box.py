"""Open box: the guess is the mode, ``lift`` or ``slide``, read from how the lid moves in the plan.

The lid is tracked (6-DoF); a plan that depicts a blocked attempt shows a lid that stays put, and then
the wrist, where given, decides: where the hand went to work.
"""

from __future__ import annotations

import numpy as np

from ise.action.calibration import ThresholdReadout
from ise.action.decoder import PlanInputs, TaskDecoder
from ise.action.track import Track, track_body
from ise.params import ActionParams

READOUT = ThresholdReadout(feature="lift_score", motion="lid_motion", wrist="wrist_lift_score", still=0.02)


def features(x: PlanInputs, p: ActionParams) -> tuple[dict[str, float], dict[str, Track]]:
    """``lift_score`` = the lid's largest rise − its largest slide along −y; ``lid_motion``, its
    largest displacement; for a still lid with a wrist mask, ``wrist_lift_score``, the same score of
    the wrist's displacement at the last frame (m)."""
    lid = track_body(x.plan, x.depth, x.mask, x.cmat, p)
    d = lid.subgoals - lid.subgoals[0]
    feats = {"lift_score": float(d[:, 2].max() - (-d[:, 1]).max()), "lid_motion": float(np.linalg.norm(d, axis=1).max())}
    tracks = {"object": lid}
    if x.wrist_mask is not None and feats["lid_motion"] < READOUT.still:  # only then does the wrist decide
        wrist = track_body(x.plan, x.depth, x.wrist_mask, x.cmat, p, translation_only=True)
        dw = wrist.subgoals - wrist.subgoals[0]
        feats["wrist_lift_score"] = float(dw[-1, 2] - (-dw[-1, 1]))
        tracks["wrist"] = wrist
    return feats, tracks


DECODER = TaskDecoder(task="open_box", features=features, readout=READOUT, wrist="fallback")
