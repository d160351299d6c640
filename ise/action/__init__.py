"""Action Module (SPEC §2 step 3): a plan video → the task's policy parameter → the scripted controller.

Public API:

- ``decode_plan(task, plan, depth, mask, cmat, *, wrist_mask=None, goal=None, params=None, calibration=None)``
  → ``Decoded`` (``guess`` for ``ise.envs.make_policy``, ``features``, ``subgoals`` (8, 3),
  ``wrist_subgoals``, ``seconds``). ``plan`` is uint8 (8, H, W, 3) with frame 0 = the current scene;
  ``depth``, ``mask`` (the object), ``wrist_mask`` and ``cmat`` come from the *real* first frame:
  ``env.observe("object")`` and ``env.render_segmentation("wrist")``. ``TRACKED`` says which masks a
  task needs (the bars and the brick need the wrist's).
- ``extract_features`` (the same without the calibrated mapping), ``fit_calibration``,
  ``apply_calibration``, ``load_calibration`` (the committed ``ise/action/calibration.json``).
- ``track_body`` → ``Track``: the AVDC tracker (template search + OpenCV flow, RANSAC, 6-DoF
  reprojection fit, chained subgoals); ``ise.action.geometry`` holds lifting and the rigid fits.

Importing this package loads OpenCV and SciPy, not MuJoCo.
"""

from __future__ import annotations

from ise.action.decode import (
    CALIBRATION_PATH,
    N_PLAN_FRAMES,
    TRACKED,
    Decoded,
    Track,
    apply_calibration,
    decode_plan,
    extract_features,
    fit_calibration,
    load_calibration,
    track_body,
)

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
