"""The Meta-World System Identification Suite: five Sawyer tasks with a hidden physical parameter.

Public API (the rest of the pipeline relies on these names):

- ``TASKS``: the task names.
- ``make_env(task, image_size=128, max_steps=500)``: build a task env.
- ``env.reset(seed=s, options={"hidden": θ})``: the scene of seed ``s`` with hidden parameter θ
  (drawn from the evaluation range when omitted); the first frame is the same for every θ.
- ``env.render()`` → (H, W, 3) uint8; ``env.render_depth()`` → metric depth; ``env.render_segmentation
  ("object" | "wrist")`` → bool mask; ``env.camera_matrix()`` → 3×4 projection; ``env.observe()`` all four.
- ``oracle_guess(task, θ)``: the guess that solves the task (the policy never reads θ).
- ``make_policy(task, guess)`` and ``rollout(env, guess, frame_stride=k)`` → success, length, frames.

Importing this package is cheap; MuJoCo and Meta-World load on the first ``make_env``.
"""

from __future__ import annotations

from ise.constants import TASKS
from ise.envs.runner import Rollout, rollout
from ise.envs.spec import SPECS, TaskSpec, get_spec

__all__ = ["SPECS", "TASKS", "Rollout", "TaskSpec", "get_spec", "make_env", "make_policy", "oracle_guess", "rollout"]


def _classes(task: str):
    get_spec(task)  # clear error for unknown names
    if task in ("push_bar", "pick_bar"):
        from ise.envs import bars

        return {"push_bar": (bars.PushBarEnv, bars.PushBarPolicy), "pick_bar": (bars.PickBarEnv, bars.PickBarPolicy)}[task]
    if task == "slide_brick":
        from ise.envs import brick

        return brick.SlideBrickEnv, brick.SlideBrickPolicy
    if task == "open_box":
        from ise.envs import box

        return box.OpenBoxEnv, box.OpenBoxPolicy
    from ise.envs import faucet

    return faucet.TurnFaucetEnv, faucet.TurnFaucetPolicy


def make_env(task: str, image_size: int = 128, max_steps: int = 500):
    """Build the env of ``task`` rendering ``image_size``² frames, with a ``max_steps`` horizon."""
    if not 16 <= int(image_size) <= 1024:
        raise ValueError(f"image_size must be in [16, 1024], got {image_size}")
    if int(max_steps) < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    env_cls, _ = _classes(task)
    return env_cls(image_size=image_size, max_steps=max_steps)


def make_policy(task: str, guess):
    """The scripted policy of ``task`` taking ``guess`` (clipped to the task's guess range)."""
    spec = get_spec(task)
    guess = spec.check_guess(guess)
    if spec.continuous:
        guess = min(max(guess, spec.guess_low), spec.guess_high)
    _, policy_cls = _classes(task)
    return policy_cls(guess)


def oracle_guess(task: str, theta):
    """The correct guess for hidden parameter θ (SPEC §3).

    Bars: the contact point sits on the hidden COM, ``−0.9·θ`` from the visible centre. Brick: the push
    height measured by the friction × height sweep (``ise/envs/brick_heights.json``). Box and faucet: the
    mode itself.
    """
    spec = get_spec(task)
    theta = spec.check_hidden(theta)
    if task in ("push_bar", "pick_bar"):
        from ise.envs.spec import COM_SCALE

        return COM_SCALE * theta
    if task == "slide_brick":
        from ise.envs.brick_table import push_height

        return push_height(theta)
    return theta
