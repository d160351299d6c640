"""Pick bar: the guess is where along the bar the hand grasps it (``_bars``: the wrist's offset from
the bar's visible centre at contact), read with one linear map per timing regime."""

from __future__ import annotations

from ise.action.calibration import LinearReadout
from ise.action.decoder import PlanInputs, TaskDecoder
from ise.action.tasks._bars import read_contact
from ise.action.track import Track
from ise.params import ActionParams


def features(x: PlanInputs, p: ActionParams) -> tuple[dict[str, float], dict[str, Track]]:
    """``offset`` (m) and ``contact_frame``, the regime: a failed attempt moves the bar by frame 1,
    a success by frames 3–5."""
    c = read_contact(x, p)
    return {"offset": c.offset, "contact_frame": float(c.frame)}, c.tracks


DECODER = TaskDecoder(
    task="pick_bar",
    features=features,
    readout=LinearReadout(features=("offset",), regime="contact_frame", split=2),
    wrist="required",
)
