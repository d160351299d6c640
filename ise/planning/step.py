"""The trial step in the real scene: observe → (plan) → decode → reset → rollout.

One home for what every closed-loop caller does with a plan video (the evaluation's replanning loop
:func:`ise.planning.replanner.run_trials`, the conditioning measurement ``ise.eval.conditioning``, the Action Module's
measurement on ground-truth videos):

    scene = observe(env, seed, hidden)            # reset to (seed, θ); first frame, depth, masks, camera, goal
    step = act(env, scene, plan, action_params)   # decode the plan, reset to the scene, execute the guess
    step.guess, step.rollout.success, step.rollout.frames, step.seconds   # {"action", "execute"}

The scene's observation is made once and reused by every attempt on it (the first frame is the same
for every attempt and, by construction of the suite, for every θ). Executions record the video as
``EXECUTION_FRAMES`` frames evenly spaced over the episode, of which only ``READ_FRAMES`` are ever
read (retrieval's F = 8 frames, the model-space clip of refinement, the GIFs: each subsamples 8 of
16); ``frames="read"`` renders just those, ``"failed"`` those of a failed attempt only (a success's
video is read by no one unless GIFs are recorded), ``"none"`` nothing (success only), ``"all"`` all 16.
A consumer that subsamples 8 frames from the 8 read ones gets them unchanged, so its inputs are the
same as from all 16.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Literal

import numpy as np

from ise.action import decode_plan
from ise.encoders import subsample_indices
from ise.envs import rollout

EXECUTION_FRAMES = 16
"""Frames of an execution video, evenly spaced over the episode, first and last included."""
READ_FRAMES = subsample_indices(EXECUTION_FRAMES, 8)
"""The 8 of them that retrieval, refinement and the GIFs read (``subsample_indices(16, 8)``)."""

Frames = Literal["all", "read", "failed", "none"]


@dataclasses.dataclass(frozen=True)
class Scene:
    """What the agent sees of one scene before acting, and how to put the env back into it.

    Attributes:
        task, seed, hidden: the scene (θ is kept to reset the env; nothing that plans or decodes reads it).
        rgb: (H, W, 3) uint8 real first frame; depth (H, W) metric; mask (H, W) bool of the task's object;
        cmat: (3, 4) camera matrix; wrist: (H, W) bool mask of the wrist; goal: the push-bar goal disk's
            position (None for the other tasks).
    """

    task: str
    seed: int
    hidden: Any
    rgb: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    cmat: np.ndarray
    wrist: np.ndarray
    goal: np.ndarray | None

    def action_inputs(self) -> dict[str, Any]:
        """The real-scene keyword inputs of ``ise.action.decode_plan`` / ``extract_features``."""
        return {"depth": self.depth, "mask": self.mask, "cmat": self.cmat, "wrist_mask": self.wrist, "goal": self.goal}


@dataclasses.dataclass
class Step:
    """One executed attempt: the decoded plan, the execution, and seconds by component."""

    decoded: Any  # ise.action.Decoded
    rollout: Any  # ise.envs.Rollout
    seconds: dict[str, float]

    @property
    def guess(self):
        return self.decoded.guess


def observe(env, seed: int, hidden) -> Scene:
    """Reset ``env`` to the scene of ``seed`` with θ = ``hidden`` and read the first-frame inputs."""
    env.reset(seed=seed, options={"hidden": hidden})
    obs = env.observe("object")
    return Scene(env.TASK, int(seed), hidden, obs["rgb"], obs["depth"], obs["mask"], obs["cmat"],
                 env.render_segmentation("wrist"), env.visible_state().get("goal"))


def execute(env, scene: Scene, guess, frames: Frames = "read"):
    """Reset ``env`` to ``scene`` and run the scripted controller with ``guess``; the Rollout.

    ``frames``: which of the ``EXECUTION_FRAMES`` frames to render (see the module docstring); the
    simulation, hence success and length, does not depend on it.
    """
    keep = {"all": None, "read": READ_FRAMES, "failed": READ_FRAMES, "none": []}[frames]
    env.reset(seed=scene.seed, options={"hidden": scene.hidden})
    return rollout(env, guess, n_frames=EXECUTION_FRAMES, keep=keep, keep_on_success=[] if frames == "failed" else None)


def act(env, scene: Scene, plan: np.ndarray, action_params, frames: Frames = "read", calibration=None) -> Step:
    """Decode ``plan`` (uint8 (8, H, W, 3), frame 0 = the scene) against the scene and execute the guess."""
    dec = decode_plan(scene.task, plan, **scene.action_inputs(), params=action_params, calibration=calibration)
    t0 = time.perf_counter()
    ro = execute(env, scene, dec.guess, frames)
    return Step(dec, ro, {"action": dec.seconds["total"], "execute": time.perf_counter() - t0})
