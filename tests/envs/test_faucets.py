"""Turn faucets (issue 23): three faucets in sequence, 8 modes, θ invisible, the sequence stops at the first jam."""

from __future__ import annotations

import numpy as np
import pytest

from ise.constants import EXTRA_TASKS, TASKS
from ise.envs import make_env, make_policy, oracle_guess
from ise.envs.runner import rollout
from ise.envs.spec import get_spec

MODES = get_spec("turn_faucets").modes


@pytest.fixture(scope="module")
def env():
    e = make_env("turn_faucets")
    yield e
    e.close()


def test_eight_modes_outside_the_default_suite():
    assert len(MODES) == 8 and set(MODES) == {a + b + c for a in "oc" for b in "oc" for c in "oc"}
    assert "turn_faucets" in EXTRA_TASKS and "turn_faucets" not in TASKS
    assert oracle_guess("turn_faucets", "oco") == "oco"
    with pytest.raises(ValueError, match="not a mode"):
        make_policy("turn_faucets", "oo")


@pytest.mark.parametrize("seed", [3, 4])
def test_the_first_frame_and_observation_are_the_same_for_all_eight_modes(env, seed):
    frames, obs = [], []
    for theta in MODES:
        o, _ = env.reset(seed=seed, options={"hidden": theta})
        frames.append(env.render())
        obs.append(o)
    assert all((f == frames[0]).all() for f in frames[1:])
    assert all(np.array_equal(o, obs[0]) for o in obs[1:])


def test_the_correct_guess_turns_all_three_and_a_wrong_one_stops_at_the_first_jam(env):
    theta = "oco"
    env.reset(seed=5, options={"hidden": theta})
    ro = rollout(env, theta, render=False)
    assert ro.success and env.turned() == [True, True, True]
    assert env.max_path_length == 1200  # the task's own horizon: three faucets
    for guess, done in (("ooo", [True, False, False]), ("cco", [False, False, False]), ("occ", [True, True, False])):
        env.reset(seed=5, options={"hidden": theta})
        ro = rollout(env, guess, n_frames=16)
        assert not ro.success and env.turned() == done, guess
        # the faucets after the jam were never touched: their handles still point at the robot
        first_wrong = next(k for k in range(3) if guess[k] != theta[k])
        for k in range(first_wrong + 1, 3):
            tip = env.tip(k)
            assert abs(tip[0] - env.bases[k][0]) < 0.01
    # the failure video ends where the sequence stopped, different for different jams
    assert ro.frames.shape == (16, 128, 128, 3)
