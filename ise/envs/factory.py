"""Building a task's env and scripted policy by name, and the oracle guess (the ``ise.envs`` API).

The task modules load MuJoCo and Meta-World when imported, so they are imported inside ``_classes``:
``import ise.envs`` stays cheap until the first ``make_env`` / ``make_policy``.
"""

from __future__ import annotations

from ise.envs.brick_heights import push_height
from ise.envs.spec import COM_SCALE, get_spec


def _classes(task: str):
    get_spec(task)  # clear error for unknown names
    if task in ("push_bar", "pick_bar"):
        from ise.envs import bars

        return {"push_bar": (bars.PushBarEnv, bars.PushBarPolicy), "pick_bar": (bars.PickBarEnv, bars.PickBarPolicy)}[task]
    if task == "slide_brick":
        from ise.envs import brick

        return brick.SlideBrickEnv, brick.SlideBrickPolicy
    if task == "turn_faucets":
        from ise.envs import faucets

        return faucets.TurnFaucetsEnv, faucets.TurnFaucetsPolicy
    if task == "open_door":
        from ise.envs import door

        return door.OpenDoorEnv, door.OpenDoorPolicy
    if task == "open_box":
        from ise.envs import box

        return box.OpenBoxEnv, box.OpenBoxPolicy
    from ise.envs import faucet

    return faucet.TurnFaucetEnv, faucet.TurnFaucetPolicy


def make_env(task: str, image_size: int = 128, max_steps: int | None = None, background: str = "plain",
             appearance: str = "default"):
    """Build the env of ``task`` rendering ``image_size``² frames, with a ``max_steps`` horizon, on the
    ``background`` of :data:`ise.constants.BACKGROUNDS`, its object in the ``appearance`` of
    :data:`ise.constants.APPEARANCES` (both drawn per scene, visual only: the dynamics are the default scene's)."""
    if not 16 <= int(image_size) <= 1024:
        raise ValueError(f"image_size must be in [16, 1024], got {image_size}")
    if max_steps is not None and int(max_steps) < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    env_cls, _ = _classes(task)
    horizon = {} if max_steps is None else {"max_steps": int(max_steps)}  # None: the task's own (500; turn_faucets 1200)
    return env_cls(image_size=image_size, background=background, appearance=appearance, **horizon)


def make_policy(task: str, guess):
    """The scripted policy of ``task`` taking ``guess`` (clipped to the task's guess range)."""
    spec = get_spec(task)
    guess = spec.check_guess(guess)
    if spec.continuous:
        guess = min(max(guess, spec.guess_low), spec.guess_high)
    _, policy_cls = _classes(task)
    return policy_cls(guess)


def oracle_guess(task: str, theta):
    """The correct guess for hidden parameter θ (design §3).

    Bars: the contact point sits on the hidden COM, ``−0.9·θ`` from the visible centre. Brick: the push
    height measured by the friction × height sweep (``ise/envs/brick_heights.json``). Box and faucet: the
    mode itself.
    """
    spec = get_spec(task)
    theta = spec.check_hidden(theta)
    if task in ("push_bar", "pick_bar"):
        return COM_SCALE * theta
    if task == "slide_brick":
        return push_height(theta)
    return theta
