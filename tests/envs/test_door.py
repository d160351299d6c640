"""Open door (issue 24 part 2): push or pull, θ invisible, a wrong guess meets the stop and the door stays shut."""

from __future__ import annotations

import numpy as np
import pytest

from ise.constants import EXTRA_TASKS, TASKS
from ise.envs import make_env, make_policy, oracle_guess
from ise.envs.runner import rollout
from ise.envs.spec import get_spec

MODES = get_spec("open_door").modes


@pytest.fixture(scope="module")
def env():
    e = make_env("open_door")
    yield e
    e.close()


def test_two_modes_outside_the_default_suite():
    assert MODES == ("push", "pull")
    assert "open_door" in EXTRA_TASKS and "open_door" not in TASKS
    assert oracle_guess("open_door", "pull") == "pull"
    with pytest.raises(ValueError, match="not a mode"):
        make_policy("open_door", "open")


@pytest.mark.parametrize("seed", [3, 4])
def test_the_first_frame_and_observation_are_the_same_for_both_modes(env, seed):
    frames, obs, masks = [], [], []
    for theta in MODES:
        o, _ = env.reset(seed=seed, options={"hidden": theta})
        frames.append(env.render())
        masks.append(env.render_segmentation("object"))
        obs.append(o)
    assert (frames[0] == frames[1]).all()
    assert (masks[0] == masks[1]).all() and masks[0].sum() > 100  # the door is in view
    assert np.array_equal(obs[0], obs[1])


def test_the_modes_differ_only_in_the_hinge_range(env):
    env.reset(seed=5, options={"hidden": "push"})
    push = {k: getattr(env.model, k).copy() for k in ("jnt_range", "body_pos", "geom_size", "geom_friction", "body_mass")}
    env.reset(seed=5, options={"hidden": "pull"})
    hinge = env.joint_id("doorjoint")
    for key, value in push.items():
        now = getattr(env.model, key)
        if key == "jnt_range":
            assert tuple(value[hinge]) == (0.0, 1.57) and tuple(now[hinge]) == (-1.57, 0.0)
            value, now = np.delete(value, hinge, axis=0), np.delete(now, hinge, axis=0)
        assert np.array_equal(value, now), key


@pytest.mark.parametrize("theta", MODES)
def test_the_correct_guess_opens_the_door_and_the_wrong_one_leaves_it_shut(env, theta):
    env.reset(seed=6, options={"hidden": theta})
    ro = rollout(env, theta, render=False)
    sign = 1.0 if theta == "push" else -1.0
    assert ro.success and sign * env.angle() >= env.SUCCESS_ANGLE and ro.length < 200
    wrong = next(m for m in MODES if m != theta)
    env.reset(seed=6, options={"hidden": theta})
    ro = rollout(env, wrong, n_frames=16)
    assert not ro.success and ro.length == env.max_path_length
    assert abs(env.angle()) < 0.02  # the stop held: pressed for the whole horizon, the door did not move
    # the hand went to the door and pressed it: the failure video moves
    assert ro.frames.shape == (16, 128, 128, 3) and not np.array_equal(ro.frames[0], ro.frames[-1])

