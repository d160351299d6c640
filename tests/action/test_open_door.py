"""The door's Action Module on real rollouts: an opened door's direction decodes to the guess that opened it,
a blocked attempt's door stays still (issue 24 part 2)."""

from __future__ import annotations

import pytest

from ise.action import apply_calibration, extract_features, fit_calibration
from ise.encoders import subsample_indices
from ise.envs import make_env, rollout


@pytest.fixture(scope="module")
def videos():
    """(θ, guess, success, features) of both guesses on both modes, 3 scenes (seeds 300-302)."""
    env = make_env("open_door")
    out = []
    for seed in (300, 301, 302):
        for theta in ("push", "pull"):
            for guess in ("push", "pull"):
                env.reset(seed=seed, options={"hidden": theta})
                first = env.observe("object")
                ro = rollout(env, guess, n_frames=16)
                plan = ro.frames[subsample_indices(16, 8)]
                feats, tracks = extract_features("open_door", plan, first["depth"], first["mask"], first["cmat"])
                out.append((seed, theta, guess, ro.success, feats))
    env.close()
    return out


def test_an_opened_door_moves_its_way_and_a_blocked_one_stays_still(videos):
    for seed, theta, guess, success, feats in videos:
        assert success == (theta == guess)
        if success:
            assert feats["door_motion"] > 0.05 and (feats["dy"] > 0.05 if guess == "push" else feats["dy"] < -0.05), (seed, guess, feats)
        else:
            assert feats["door_motion"] < 0.03, (seed, theta, guess, feats)


def test_a_threshold_fitted_on_two_scenes_decodes_the_third(videos):
    train = [v for v in videos if v[0] != 302]
    calib = fit_calibration("open_door", [v[4] for v in train], [v[2] for v in train])
    assert calib["feature"] == "dy" and {calib["above"], calib["below"]} == {"push", "pull"} and "still" not in calib
    for seed, theta, guess, success, feats in videos:
        if seed == 302 and success:
            assert apply_calibration("open_door", feats, calib) == guess
