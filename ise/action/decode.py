"""Plan video → tracked bodies → the task's policy parameter (design §2 step 3): the entry point.

1. check the inputs against the task's decoder (``ise.action.tasks.<task>``: which masks and whether
   the goal it needs);
2. the decoder's features: the bodies it tracks through the plan (``ise.action.track``, the AVDC
   tracker) read in the world frame;
3. the decoder's read-out, with constants *calibrated on ground-truth videos*
   (``benchmarks/action.py --fit`` → ``ise/action/calibration.json``, see ``ise.action.calibration``),
   never with an assumed sign.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from ise.action.calibration import CALIBRATION_PATH, load_calibration
from ise.action.tasks import get_decoder
from ise.envs.spec import get_spec
from ise.params import ActionParams

__all__ = ["CALIBRATION_PATH", "Decoded", "apply_calibration", "decode_plan", "extract_features", "fit_calibration"]


@dataclasses.dataclass
class Decoded:
    """What the Action Module read off a plan.

    Attributes:
        task: the task.
        guess: the policy parameter (float for the continuous tasks, mode name otherwise), ready for
            ``ise.envs.make_policy(task, guess)``.
        features: the features the read-out reads (``ise.action.tasks.<task>.features``).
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
    """The task's features, without the calibrated mapping (what ``--fit`` fits on).

    Same arguments as :func:`decode_plan`. Returns the features and the tracks (``object``, and
    ``wrist`` where the wrist was tracked).
    """
    get_spec(task)  # unknown task → ValueError listing the tasks
    decoder = get_decoder(task)
    inputs = decoder.check(plan, depth, mask, cmat, wrist_mask, goal)
    return decoder.features(inputs, params or ActionParams())


def fit_calibration(task: str, features: list[dict[str, float]], guesses: list) -> dict[str, Any]:
    """Fit the feature → guess mapping of ``task`` on ground-truth videos (their features and the
    guesses that produced them): the task's read-out (``ise.action.calibration``)."""
    return get_decoder(task).fit(features, guesses)


def apply_calibration(task: str, features: dict[str, float], calib: dict[str, Any]) -> float | str:
    """The guess the calibrated mapping gives for one plan's features (continuous guesses are clipped
    to the task's guess range)."""
    return get_decoder(task).apply(features, calib)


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
        wrist_mask: (H, W) bool segmentation of the robot wrist (``env.render_segmentation("wrist")``):
            required where the task's decoder says ``wrist="required"`` (push_bar, pick_bar,
            slide_brick); optional for the others (open_box, turn_faucet: used when the lid or handle
            does not move).
        goal: (3,) world position of the goal (``env.visible_state()["goal"]``): required where the
            decoder reads it (push_bar: the goal disk its controller pushes towards), ignored otherwise.
        params: tracking settings (default: ``ActionParams()``, the params.yaml defaults).
        calibration: constants per task (default: :func:`ise.action.calibration.load_calibration`).

    Raises:
        ValueError: unknown task; plan not uint8 with 8 frames of shape (H, W, 3); depth, mask or
            camera matrix of the wrong shape or invalid; an empty mask; a missing wrist_mask or goal
            the task's decoder needs; no calibration for the task.
    """
    t0 = time.perf_counter()
    feats, tracks = extract_features(task, plan, depth, mask, cmat, wrist_mask=wrist_mask, goal=goal, params=params)
    t1 = time.perf_counter()
    calib = load_calibration() if calibration is None else calibration
    if task not in calib:
        raise ValueError(f"no action calibration for task {task!r}: run `python benchmarks/action.py --fit`")
    guess = apply_calibration(task, feats, calib[task])
    wrist = tracks.get("wrist")
    return Decoded(task, guess, feats, tracks["object"].subgoals,
                   None if wrist is None else wrist.subgoals,
                   {"track": t1 - t0, "total": time.perf_counter() - t0})
