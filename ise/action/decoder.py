"""What a task's decoder is: the inputs it needs, its features, its read-out; and the input checks.

Each task has one :class:`TaskDecoder` in its own module of ``ise.action.tasks``. ``decode_plan``
checks the inputs against it (:meth:`TaskDecoder.check`), computes its features and reads the guess
with its read-out (``ise.action.calibration``).

Layout (design §S rule 7): a plan is uint8 (T = 8, H, W, 3), frame 0 = the current scene; the dataset's
16 stored frames are subsampled with ``ise.encoders.subsample_indices(16, 8)``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Literal

import numpy as np

from ise.action.calibration import LinearReadout, ThresholdReadout
from ise.action.track import Track
from ise.envs.spec import get_spec
from ise.params import ActionParams

__all__ = ["MIN_MASK_PIXELS", "N_PLAN_FRAMES", "PlanInputs", "TaskDecoder"]

N_PLAN_FRAMES = 8
"""Frames of a plan: the current scene plus 7 generated frames (design §4)."""
MIN_MASK_PIXELS = 4
"""A mask with fewer pixels means the body is not visible in the first frame."""


@dataclasses.dataclass(frozen=True)
class PlanInputs:
    """A plan and the real first frame's measurements, checked (see :meth:`TaskDecoder.check`).

    Attributes:
        plan: uint8 (8, H, W, 3), frame 0 = the current scene.
        depth: (H, W) float metric depth of the real current scene along the optical axis (m).
        mask: (H, W) bool, the task's object in the real current scene.
        cmat: (3, 4) float camera matrix.
        wrist_mask: (H, W) bool, the robot wrist, or None where it was not given.
        goal: (3,) float world position of the goal, or None where the task does not read it.
    """

    plan: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    cmat: np.ndarray
    wrist_mask: np.ndarray | None
    goal: np.ndarray | None


Features = Callable[[PlanInputs, ActionParams], tuple[dict[str, float], dict[str, Track]]]
"""A task's feature extraction: checked inputs and tracking settings → the features (world frame, m)
and the tracks it made (``object``, and ``wrist`` where the wrist was tracked)."""


@dataclasses.dataclass(frozen=True)
class TaskDecoder:
    """One task's Action Module: what it needs, its features, its read-out.

    Attributes:
        task: the task, one of ``ise.constants.TASKS``.
        features: the feature extraction (see ``Features``).
        readout: the calibrated mapping from the features to the guess.
        wrist: ``required``: the features always read the wrist, so ``wrist_mask`` must be given;
            ``fallback``: the wrist is read only for plans whose object stays still, ``wrist_mask`` is
            optional.
        goal: why the features read the goal position (shown when ``goal`` is missing), or None where
            they do not read it (a given goal is then ignored).
    """

    task: str
    features: Features
    readout: LinearReadout | ThresholdReadout
    wrist: Literal["required", "fallback"]
    goal: str | None = None

    def check(self, plan: Any, depth: Any, mask: Any, cmat: Any, wrist_mask: Any = None,
              goal: Any = None) -> PlanInputs:
        """Check the inputs of ``decode_plan`` against what this decoder needs.

        Raises:
            ValueError: plan not uint8 with 8 frames of shape (H, W, 3); depth, mask or camera matrix
                of the wrong shape or invalid; an empty mask; ``wrist_mask`` missing where the wrist is
                required; ``goal`` missing or not a finite (3,) position where it is read.
        """
        plan = np.asarray(plan)
        if plan.dtype != np.uint8 or plan.ndim != 4 or plan.shape[-1] != 3:
            raise ValueError(f"plan must be uint8 (T, H, W, 3) RGB frames, got {plan.dtype} {plan.shape}")
        if plan.shape[0] != N_PLAN_FRAMES:
            raise ValueError(f"plan must have {N_PLAN_FRAMES} frames (the current scene + 7), got {plan.shape[0]}; "
                             f"subsample longer videos with ise.encoders.subsample_indices(len(video), {N_PLAN_FRAMES})")
        hw = plan.shape[1:3]
        depth = np.asarray(depth, dtype=float)
        if depth.shape != hw:
            raise ValueError(f"depth must be (H, W) = {hw} like the plan's frames, got {depth.shape}")
        if not np.all(np.isfinite(depth)) or depth.min() <= 0:
            raise ValueError("depth must be finite and positive (metric depth along the optical axis, m)")
        cmat = np.asarray(cmat, dtype=float)
        if cmat.shape != (3, 4) or not np.all(np.isfinite(cmat)):
            raise ValueError(f"cmat must be a finite (3, 4) camera matrix, got shape {cmat.shape}")
        masks = {"mask": mask}
        if wrist_mask is not None:
            masks["wrist_mask"] = wrist_mask
        elif self.wrist == "required":
            raise ValueError(f"task {self.task!r} tracks the robot wrist: pass wrist_mask=env.observe('wrist')['mask']")
        if self.goal is None:
            goal = None
        else:
            if goal is None:
                raise ValueError(f"task {self.task!r} {self.goal}: pass goal=env.visible_state()['goal']")
            goal = np.asarray(goal, dtype=float)
            if goal.shape != (3,) or not np.all(np.isfinite(goal)):
                raise ValueError(f"goal must be a finite (3,) world position (m), got shape {goal.shape}")
        out = {}
        for name, m in masks.items():
            m = np.asarray(m)
            if m.shape != hw:
                raise ValueError(f"{name} must be (H, W) = {hw} like the plan's frames, got {m.shape}")
            if m.dtype != bool:
                raise ValueError(f"{name} must be a bool array, got {m.dtype}")
            if m.sum() < MIN_MASK_PIXELS:
                raise ValueError(f"{name} is empty ({int(m.sum())} pixels): the tracked body is not visible in the "
                                 f"first frame (need ≥ {MIN_MASK_PIXELS} pixels)")
            out[name] = m
        return PlanInputs(plan, depth, out["mask"], cmat, out.get("wrist_mask"), goal)

    def fit(self, features: list[dict[str, float]], guesses: list) -> dict[str, Any]:
        """Fit the read-out on ground-truth videos (their features and the guesses that produced them)."""
        return self.readout.fit(get_spec(self.task), features, guesses)

    def apply(self, features: dict[str, float], calib: dict[str, Any]) -> float | str:
        """The guess the fitted read-out ``calib`` gives for one plan's features."""
        return self.readout.apply(get_spec(self.task), features, calib)
