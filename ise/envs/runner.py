"""Running one attempt: the scripted guess-conditioned policy in a reset env, with recorded frames."""

from __future__ import annotations

import dataclasses

import numpy as np

from ise.envs.factory import make_policy


@dataclasses.dataclass
class Rollout:
    """One executed attempt.

    Attributes:
        success: the task's success condition held before the horizon ended.
        length: env steps taken (the episode stops at the first success).
        frames: (T, H, W, 3) uint8: the first frame, every k-th step, and the last frame.
        frame_steps: (T,) the env step each frame was rendered after (0 = the reset state).
    """

    success: bool
    length: int
    frames: np.ndarray
    frame_steps: np.ndarray


def rollout(
    env, guess, *, frame_stride: int = 4, render: bool = True, n_frames: int | None = None, keep=None, policy=None,
    keep_on_success=None,
) -> Rollout:
    """Run the task's scripted policy for ``guess`` from the env's current (freshly reset) state.

    Args:
        env: an env from :func:`ise.envs.make_env`, reset with the seed and θ of the attempt.
        guess: the policy parameter (a float for continuous tasks, a mode name for discrete ones).
        frame_stride: keep the frame after every ``frame_stride``-th step (plus the first and last).
        render: record frames (False: success and length only, for fast sweeps).
        n_frames: instead of every k-th step, return exactly ``n_frames`` frames evenly spaced over
            the episode, first (reset state) and last included. The simulator state is recorded every
            step and only the chosen steps are rendered afterwards (a render costs ~25 steps).
        keep: with ``n_frames``, render only these indices into the ``n_frames`` evenly spaced frames
            (e.g. the 8 a consumer subsamples; an empty list renders none): ``frames`` and
            ``frame_steps`` then hold just those, and the simulation is the same.
        policy: a policy object to run instead of the task's scripted one (same call signature).
        keep_on_success: with ``n_frames``, the indices to render instead of ``keep`` when the attempt
            succeeds (e.g. none, for a caller that only reads failures' videos); None: ``keep``.
    """
    if n_frames is not None:
        return _rollout_even(env, guess, n_frames, policy, keep, keep_on_success)
    if keep is not None or keep_on_success is not None:
        raise ValueError("keep selects among the n_frames evenly spaced frames: pass n_frames too")
    if frame_stride < 1:
        raise ValueError(f"frame_stride must be >= 1, got {frame_stride}")
    if env.curr_path_length != 0:
        raise RuntimeError("rollout needs a freshly reset env: call env.reset(seed=..., options=...) first")
    policy = make_policy(env.TASK, guess) if policy is None else policy
    frames, steps = ([env.render()], [0]) if render else ([], [])
    success, t = False, 0
    for t in range(1, env.max_path_length + 1):
        success = env.advance(policy(env))  # step without the observation (SysIdEnv.advance)
        if render and (t % frame_stride == 0 or success or t == env.max_path_length):
            frames.append(env.render())
            steps.append(t)
        if success:
            break
    shape = (0, env.image_size, env.image_size, 3)
    return Rollout(
        success=success,
        length=t,
        frames=np.stack(frames) if frames else np.zeros(shape, np.uint8),
        frame_steps=np.asarray(steps, dtype=np.int32),
    )


def _snapshot(env) -> tuple[np.ndarray, ...]:
    d = env.data
    return d.qpos.copy(), d.qvel.copy(), d.mocap_pos.copy(), d.mocap_quat.copy()


def _restore(env, snap) -> None:
    import mujoco

    d = env.data
    d.qpos[:], d.qvel[:], d.mocap_pos[:], d.mocap_quat[:] = snap
    mujoco.mj_forward(env.model, d)


def even_steps(length: int, n_frames: int) -> np.ndarray:
    """``n_frames`` step indices evenly spaced over [0, length], both ends included."""
    return np.rint(np.linspace(0, length, n_frames)).astype(np.int32)


def _rollout_even(env, guess, n_frames: int, policy, keep=None, keep_on_success=None) -> Rollout:
    if n_frames < 2:
        raise ValueError(f"n_frames must be >= 2 (first and last frame), got {n_frames}")
    if env.curr_path_length != 0:
        raise RuntimeError("rollout needs a freshly reset env: call env.reset(seed=..., options=...) first")
    policy = make_policy(env.TASK, guess) if policy is None else policy
    snaps = [_snapshot(env)]
    success, t = False, 0
    for t in range(1, env.max_path_length + 1):
        success = env.advance(policy(env))
        snaps.append(_snapshot(env))
        if success:
            break
    steps = even_steps(t, n_frames)
    if success and keep_on_success is not None:
        keep = keep_on_success
    if keep is not None:
        keep = np.asarray(keep, dtype=np.int64)
        if ((keep < 0) | (keep >= n_frames)).any():
            raise ValueError(f"keep must index the {n_frames} frames, got {keep.tolist()}")
        steps = steps[keep]
    frames = []
    for s in steps:
        # Kinematics are a function of qpos (and mocap) alone, so restoring the recorded state and
        # running mj_forward reproduces exactly the pose that was simulated at that step.
        _restore(env, snaps[s])
        frames.append(env.render())
    _restore(env, snaps[-1])
    shape = (0, env.image_size, env.image_size, 3)
    return Rollout(success=success, length=t, frames=np.stack(frames) if frames else np.zeros(shape, np.uint8),
                   frame_steps=steps)
