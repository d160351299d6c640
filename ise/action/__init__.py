"""Action Module (design §2 step 3): a plan video → the task's policy parameter → the scripted controller.

Public API:

- ``decode_plan(task, plan, depth, mask, cmat, *, wrist_mask=None, goal=None, params=None, calibration=None)``
  → ``Decoded`` (``guess`` for ``ise.envs.make_policy``, ``features``, ``subgoals`` (8, 3),
  ``wrist_subgoals``, ``seconds``). ``plan`` is uint8 (8, H, W, 3) with frame 0 = the current scene;
  ``depth``, ``mask`` (the object), ``wrist_mask`` and ``cmat`` come from the *real* first frame:
  ``env.observe("object")`` and ``env.render_segmentation("wrist")``. The task's decoder says which
  it needs (``get_decoder(task).wrist``, ``.goal``: the bars and the brick need the wrist's mask,
  push bar the goal).
- ``extract_features`` (the same without the calibrated mapping), ``fit_calibration``,
  ``apply_calibration``, ``check_fitted_data`` (were the constants fitted on this collection?), ``load_calibration`` (the committed ``ise/action/calibration.json``,
  ``CALIBRATION_PATH``).

Layout:

- ``decode``: the entry point above;
- ``decoder``: ``TaskDecoder`` (what a task's decoder needs, its features, its read-out) and the input
  checks;
- ``tasks/<task>.py``: one ``DECODER`` per task (``DECODERS``, ``get_decoder``); adding a task is one
  new module there;
- ``track``: ``track_body`` → ``Track``, the AVDC tracker (template search + OpenCV flow, RANSAC,
  6-DoF reprojection fit, chained subgoals); ``flow`` and ``geometry`` hold its parts;
- ``calibration``: the read-outs (``LinearReadout``, ``ThresholdReadout``) and their fit.

Importing this package loads OpenCV and SciPy, not MuJoCo.
"""

from __future__ import annotations

from ise.action.calibration import CALIBRATION_PATH, check_fitted_data, load_calibration
from ise.action.decode import Decoded, apply_calibration, decode_plan, extract_features, fit_calibration
from ise.action.decoder import N_PLAN_FRAMES, TaskDecoder
from ise.action.tasks import DECODERS, get_decoder
from ise.action.track import Track, track_body

__all__ = [
    "CALIBRATION_PATH",
    "DECODERS",
    "N_PLAN_FRAMES",
    "Decoded",
    "TaskDecoder",
    "Track",
    "apply_calibration",
    "check_fitted_data",
    "decode_plan",
    "extract_features",
    "fit_calibration",
    "get_decoder",
    "load_calibration",
    "track_body",
]
