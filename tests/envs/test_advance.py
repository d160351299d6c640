"""``SysIdEnv.advance`` (the rollouts' step without an observation) simulates exactly what ``step`` does."""

from __future__ import annotations

import numpy as np
import pytest

from ise.constants import ALL_TASKS
from ise.envs import make_env, make_policy, oracle_guess
from ise.envs.calibration import eval_hidden
from ise.eval.appearance import wrong_guess

pytestmark = pytest.mark.sim


def _trajectory(env, task: str, seed: int, theta, guess, lean: bool, steps: int) -> tuple[list, list]:
    env.reset(seed=seed, options={"hidden": theta})
    policy = make_policy(task, guess)
    states, successes = [], []
    for _ in range(steps):
        action = policy(env)
        if lean:
            successes.append(env.advance(action))
        else:
            successes.append(bool(env.step(action)[4]["success"]))
        d = env.data
        states.append(np.concatenate([d.qpos, d.qvel, d.mocap_pos.ravel(), d.mocap_quat.ravel(), d.xpos.ravel()]))
    return states, successes


@pytest.mark.parametrize("task", ALL_TASKS)
def test_advance_is_step_state_for_state(task):
    env = make_env(task)
    try:
        seed = 4242
        theta = eval_hidden(task, seed)
        wrong, _ = wrong_guess(env, task, seed, theta)  # a guess that fails in this scene: the whole horizon, contacts
        assert wrong is not None
        for guess in (oracle_guess(task, theta), wrong):
            s_step, ok_step = _trajectory(env, task, seed, theta, guess, lean=False, steps=300)
            s_adv, ok_adv = _trajectory(env, task, seed, theta, guess, lean=True, steps=300)
            assert ok_step == ok_adv, f"{task}, guess {guess}: success differs between step and advance"
            for t, (a, b) in enumerate(zip(s_step, s_adv)):
                assert np.array_equal(a, b), f"{task}, guess {guess}: state differs at step {t + 1}"
            assert env.curr_path_length == 300
    finally:
        env.close()


def test_advance_refuses_bad_actions_and_a_finished_episode():
    env = make_env("push_bar", max_steps=2)
    try:
        env.reset(seed=0, options={"hidden": 0.0})
        with pytest.raises(ValueError, match="4 entries"):
            env.advance(np.zeros(3))
        env.advance(np.zeros(4))
        env.advance(np.zeros(4))
        with pytest.raises(ValueError, match="reset"):
            env.advance(np.zeros(4))
    finally:
        env.close()
