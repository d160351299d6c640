"""Open door (issue 24's push-or-pull door, an extra task): the guess is the mode, ``push`` or ``pull``,
read from which way the door moves in the plan (push swings it away from the robot, +y).

The door (panel and handle) is tracked (6-DoF) and its motion is measured from plan frame
``SETTLED`` on: by then the hand has reached the door, and its arrival in front of the panel, which
the tracker partly follows (the hand occludes the panel), is left out. A plan that depicts a blocked
attempt shows a door that stays put; there is no wrist rule yet (the AVDC wrist tracker loses the
hand on its 30 cm approach between frames 0 and 1), so such a plan is read by the door's rule, on
whichever side of the threshold its near-zero motion falls. The fit leaves still videos out
(``ThresholdReadout``): the threshold is fitted on videos whose door opened.
"""

from __future__ import annotations

import numpy as np

from ise.action.calibration import ThresholdReadout
from ise.action.decoder import PlanInputs, TaskDecoder
from ise.action.track import Track, track_body
from ise.params import ActionParams

SETTLED = 2
"""Plan frame from which the door's motion is measured (the module docstring)."""

READOUT = ThresholdReadout(feature="dy", motion="door_motion", wrist="wrist_dx", still=0.02)
"""``wrist_dx`` is never computed (no wrist rule, see the module docstring), so no still rule is fitted."""


def features(x: PlanInputs, p: ActionParams) -> tuple[dict[str, float], dict[str, Track]]:
    """``dy``, the door's tracked point's y displacement of largest magnitude from plan frame
    ``SETTLED`` on; ``door_motion``, its largest displacement over those frames (m)."""
    door = track_body(x.plan, x.depth, x.mask, x.cmat, p)
    d = door.subgoals[SETTLED:] - door.subgoals[SETTLED]
    feats = {"dy": float(d[np.argmax(np.abs(d[:, 1])), 1]), "door_motion": float(np.linalg.norm(d, axis=1).max())}
    return feats, {"object": door}


DECODER = TaskDecoder(task="open_door", features=features, readout=READOUT, wrist="fallback")
