"""Scene options (``ise.envs.base``; ``evaluate.background``, ``evaluate.appearance``): noisy table and floor,
a recoloured task object. Visual only, drawn per scene from the seed, θ invisible; the defaults leave the
scene exactly as before (the layout and θ streams are unchanged, the model is never written)."""

from __future__ import annotations

import numpy as np
import pytest

from ise.constants import APPEARANCES, BACKGROUNDS
from ise.envs import make_env, oracle_guess
from ise.envs.runner import rollout
from ise.params import EvaluateParams, SweepsParams

NOISY = [b for b in BACKGROUNDS if b != "plain"]


@pytest.fixture(scope="module")
def brick_envs():
    built = {b: make_env("slide_brick", background=b) for b in BACKGROUNDS}
    yield built
    for env in built.values():
        env.close()


@pytest.mark.parametrize("background", NOISY)
def test_a_noisy_background_changes_the_table_and_floor_only_not_the_task_object(brick_envs, background):
    plain, noisy = brick_envs["plain"], brick_envs[background]
    frames = {}
    for name, env in (("plain", plain), (background, noisy)):
        env.reset(seed=11, options={"hidden": 0.3})
        frames[name] = (env.render(), env.render_segmentation("object"))
    (rgb_p, mask_p), (rgb_n, mask_n) = frames["plain"], frames[background]
    assert (mask_p == mask_n).all()  # the same scene geometry
    changed = (rgb_p != rgb_n).any(-1)
    assert changed.mean() > 0.3  # the table and floor fill much of the view
    # the brick's own pixels (eroded away from its edges, where texture filtering blends) keep their colour
    from scipy.ndimage import binary_erosion

    inner = binary_erosion(mask_p, iterations=2)
    assert inner.sum() > 20 and changed[inner].mean() < 0.05


@pytest.mark.parametrize("background", NOISY)
def test_the_background_is_drawn_per_seed_and_repeats_with_it(brick_envs, background):
    env = brick_envs[background]
    shots = []
    for seed in (5, 6, 5):
        env.reset(seed=seed, options={"hidden": 0.3})
        shots.append(env.render())
    assert (shots[0] == shots[2]).all() and not (shots[0] == shots[1]).all()
    # back to plain: the model's textures are metaworld's again
    plain = make_env("slide_brick")
    try:
        plain.reset(seed=5, options={"hidden": 0.3})
        env.background = "plain"
        env.reset(seed=5, options={"hidden": 0.3})
        assert (env.render() == plain.render()).all()
    finally:
        env.background = background
        plain.close()


@pytest.mark.parametrize("task, thetas", [("slide_brick", (0.24, 0.40)), ("open_box", ("lift", "slide")),
                                          ("push_bar", (-0.18, 0.18))])
def test_theta_stays_invisible_on_a_noisy_background_and_in_a_random_appearance(task, thetas):
    env = make_env(task, background="pixel_noise", appearance="randomized")
    try:
        firsts = []
        for theta in thetas:
            env.reset(seed=21, options={"hidden": theta})
            firsts.append(env.render())
        assert (firsts[0] == firsts[1]).all()
    finally:
        env.close()


@pytest.mark.parametrize("task, theta", [("slide_brick", 0.31), ("open_box", "slide")])
def test_the_dynamics_are_the_plain_scenes(task, theta):
    """Same seed, θ and guess: the same states step for step, and the same outcome."""
    out = {}
    for background in BACKGROUNDS + ("randomized",):
        env = make_env(task, **({"appearance": "randomized"} if background == "randomized" else {"background": background}))
        try:
            env.reset(seed=4, options={"hidden": theta})
            ro = rollout(env, oracle_guess(task, theta), n_frames=16, keep=[0, 15])
            out[background] = (ro.success, ro.length, env.data.qpos.copy(), env.data.qvel.copy())
        finally:
            env.close()
    for background in NOISY + ["randomized"]:
        assert out[background][:2] == out["plain"][:2]
        np.testing.assert_array_equal(out[background][2], out["plain"][2])
        np.testing.assert_array_equal(out[background][3], out["plain"][3])


def test_an_unknown_background_or_appearance_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown background 'noise'.*pixel_noise"):
        make_env("open_box", background="noise")
    with pytest.raises(ValueError, match="unknown appearance 'red'.*randomized"):
        make_env("open_box", appearance="red")
    with pytest.raises(ValueError, match="background"):
        EvaluateParams.model_validate({"background": "noise"})
    with pytest.raises(ValueError, match="appearance"):
        EvaluateParams.model_validate({"appearance": "red"})


def test_both_are_sweepable_evaluation_settings():
    axes = {"noisy": {"key": "evaluate.background", "values": list(BACKGROUNDS), "variant": "ours"},
            "look": {"key": "evaluate.appearance", "values": list(APPEARANCES), "variant": "ours"}}
    assert SweepsParams.model_validate({"axes": axes}).axes["noisy"].values == list(BACKGROUNDS)


@pytest.mark.parametrize("task", ["push_bar", "open_box", "turn_faucet"])
def test_a_random_appearance_recolours_the_task_object_only_and_changes_with_the_seed(task):
    from scipy.ndimage import binary_dilation

    theta = {"push_bar": 0.0, "open_box": "lift", "turn_faucet": "open"}[task]
    default, random = make_env(task), make_env(task, appearance="randomized")
    try:
        shots = {}
        for name, env in (("default", default), ("random", random)):
            for seed in (8, 9):
                env.reset(seed=seed, options={"hidden": theta})
                shots[(name, seed)] = (env.render(), env.render_segmentation("object"))
        for seed in (8, 9):
            (rgb_d, mask), (rgb_r, mask_r) = shots[("default", seed)], shots[("random", seed)]
            assert (mask == mask_r).all()
            changed = (rgb_d != rgb_r).any(-1)
            assert changed[mask].mean() > 0.5  # the object looks different
            assert not changed[~binary_dilation(mask, iterations=2)].any()  # nothing else does
        colour = {s: shots[("random", s)][0][shots[("random", s)][1]].mean(0) for s in (8, 9)}
        assert np.abs(colour[8] - colour[9]).max() > 10  # another scene, another colour
    finally:
        default.close()
        random.close()


def test_the_defaults_never_write_the_model_and_keep_the_layout_and_theta_streams():
    env, fresh = make_env("open_box"), make_env("open_box")
    try:
        for seed in (1, 2):
            env.reset(seed=seed, options={"hidden": "lift"})
        assert (env.model.tex_data == fresh.model.tex_data).all()
        assert (env.model.geom_rgba == fresh.model.geom_rgba).all() and (env.model.geom_matid == fresh.model.geom_matid).all()
        # switched back to the defaults after repainting: metaworld's textures and materials again
        env.background, env.appearance = "pixel_noise", "randomized"
        env.reset(seed=3, options={"hidden": "lift"})
        env.background, env.appearance = "plain", "default"
        env.reset(seed=3, options={"hidden": "lift"})
        assert (env.model.tex_data == fresh.model.tex_data).all() and (env.model.geom_rgba == fresh.model.geom_rgba).all()
    finally:
        env.close()
        fresh.close()
    # the options draw from streams 2 and 3 of the seed: streams 0 and 1 (layout, θ) are those of before
    old = [np.random.default_rng(c).integers(1 << 30, size=4) for c in np.random.SeedSequence(7).spawn(2)]
    new = [np.random.default_rng(c).integers(1 << 30, size=4) for c in np.random.SeedSequence(7).spawn(4)[:2]]
    assert all((a == b).all() for a, b in zip(old, new))
