"""The suite's contracts: hidden θ is invisible, the camera matrix matches the renders, bad input fails."""

from __future__ import annotations

import numpy as np
import pytest

from ise.envs import SPECS, TASKS, make_env, make_policy, oracle_guess, rollout
from ise.envs.calibration import eval_hidden

pytestmark = pytest.mark.sim


def _thetas(task):
    spec = SPECS[task]
    return list(spec.modes) if not spec.continuous else [spec.eval_low, 0.5 * (spec.eval_low + spec.eval_high), spec.eval_high]


@pytest.mark.parametrize("task", TASKS)
def test_first_frame_identical_for_every_theta(envs, task):
    env = envs[task]
    for seed in (0, 7):
        frames, depths = [], []
        for theta in _thetas(task):
            env.reset(seed=seed, options={"hidden": theta})
            frames.append(env.render())
            depths.append(env.render_depth())
        for f, d in zip(frames[1:], depths[1:]):
            assert np.array_equal(frames[0], f), f"{task}: first frame depends on θ (seed {seed})"
            assert np.array_equal(depths[0], d), f"{task}: first-frame depth depends on θ (seed {seed})"
    # ... while the seed does change the scene
    env.reset(seed=0, options={"hidden": _thetas(task)[0]})
    a = env.render()
    env.reset(seed=1, options={"hidden": _thetas(task)[0]})
    assert not np.array_equal(a, env.render()), f"{task}: seeds 0 and 1 render the same scene"


@pytest.mark.parametrize("task", TASKS)
def test_observation_never_contains_theta(envs, task):
    env = envs[task]
    obs = [env.reset(seed=3, options={"hidden": th})[0] for th in _thetas(task)]
    for o in obs[1:]:
        assert np.array_equal(obs[0], o), f"{task}: the reset observation depends on θ"


@pytest.mark.parametrize("task", TASKS)
def test_render_shapes_and_types(envs, task):
    env = envs[task]
    env.reset(seed=0)
    ob = env.observe("object")
    assert ob["rgb"].shape == (128, 128, 3) and ob["rgb"].dtype == np.uint8
    assert ob["depth"].shape == (128, 128) and ob["depth"].dtype == np.float32
    assert ob["mask"].shape == (128, 128) and ob["mask"].dtype == bool
    assert ob["cmat"].shape == (3, 4)
    assert 0.2 < float(np.median(ob["depth"])) < 3.0, "depth is not metric"


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("target", ["object", "wrist"])
def test_camera_matrix_projects_bodies_onto_their_masks(envs, task, target):
    """A named body's projected position lands on its segmentation mask, at a plausible depth."""
    env = envs[task]
    env.reset(seed=5)
    mask = env.render_segmentation(target)
    depth = env.render_depth()
    cmat = env.camera_matrix()
    assert mask.sum() > 20, f"{task}: the {target} covers only {mask.sum()} px: not framed"
    # every edge of the image free of the object: it is fully in view
    if target == "object":
        assert not (mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any()), f"{task}: object cut by the frame"
    ids = env.subtree_geoms(env.SEGMENT[target])
    # the mask's centroid, lifted with its depth, must project back onto itself; and the body's own
    # geom centres project inside the mask's bounding box
    vs, us = np.nonzero(mask)
    pts = np.array([env.data.geom_xpos[g] for g in ids])
    uvw = cmat @ np.hstack([pts, np.ones((len(pts), 1))]).T
    u, v = uvw[0] / uvw[2], uvw[1] / uvw[2]
    inside = (u >= us.min() - 2) & (u <= us.max() + 2) & (v >= vs.min() - 2) & (v <= vs.max() + 2)
    assert inside.mean() > 0.5, f"{task}: projected {target} geoms fall outside its mask"
    # pixel -> 3D -> pixel round trip through depth at a mask pixel
    i = len(us) // 2
    uu, vv, d = us[i], vs[i], depth[vs[i], us[i]]
    full = np.vstack([cmat, [0, 0, 0, 1]])
    world = np.linalg.solve(full, np.array([uu * d, vv * d, d, 1.0]))
    back = cmat @ world
    assert np.allclose(back[:2] / back[2], [uu, vv], atol=1e-6)
    # and that 3D point lies on the tracked body: close to one of its geoms
    dist = np.min(np.linalg.norm(pts - world[:3], axis=1))
    assert dist < 0.15, f"{task}: lifted mask pixel is {dist:.3f} m from every {target} geom"


def test_camera_matrix_matches_a_known_point(envs):
    """The bar's body origin (inside the rod) projects onto a rod pixel whose depth is just in front."""
    env = envs["push_bar"]
    env.reset(seed=2)
    mask = env.render_segmentation("object")
    p = env.data.body("bar").xpos
    u, v, w = env.camera_matrix() @ np.append(p, 1.0)
    u, v = int(round(u / w)), int(round(v / w))
    assert mask[v, u], "the rod's centre does not project onto the rod's mask"
    assert 0 < w - env.render_depth()[v, u] < 0.05


@pytest.mark.parametrize("task", TASKS)
def test_oracle_guess_succeeds_and_rollout_records_frames(envs, task):
    env = envs[task]
    seed = 100_003
    theta = eval_hidden(task, seed)
    env.reset(seed=seed, options={"hidden": theta})
    first = env.render()
    r = rollout(env, oracle_guess(task, theta), frame_stride=5)
    assert r.success, f"{task}: the correct guess failed on seed {seed} (θ={theta})"
    assert r.length < 500
    assert r.frames.shape[1:] == (128, 128, 3) and r.frames.dtype == np.uint8
    assert np.array_equal(r.frames[0], first)
    assert r.frame_steps[0] == 0 and r.frame_steps[-1] == r.length
    assert np.all(np.diff(r.frame_steps) > 0) and np.all(np.diff(r.frame_steps) <= 5)


@pytest.mark.parametrize("task", ["open_box", "turn_faucet"])
def test_wrong_mode_fails(envs, task):
    env = envs[task]
    for mode in SPECS[task].modes:
        wrong = [m for m in SPECS[task].modes if m != mode][0]
        env.reset(seed=11, options={"hidden": mode})
        assert not rollout(env, wrong, render=False).success, f"{task}: guessing {wrong} solved {mode}"


def test_same_seed_same_episode(envs):
    env = envs["pick_bar"]
    runs = []
    for _ in range(2):
        env.reset(seed=4, options={"hidden": 0.07})
        runs.append(rollout(env, oracle_guess("pick_bar", 0.07), frame_stride=10))
    assert runs[0].length == runs[1].length and np.array_equal(runs[0].frames, runs[1].frames)


def test_bar_com_follows_theta(envs):
    env = envs["push_bar"]
    for theta in (-0.18, 0.0, 0.1):
        env.reset(seed=0, options={"hidden": theta})
        offset = env.com() - env.data.body("bar").xpos
        assert np.allclose(offset, [-0.9 * theta, 0, 0], atol=1e-9)


# ----------------------------------------------------------------------------------- bad input
def test_unknown_task_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown task 'push_ball'.*push_bar"):
        make_env("push_ball")
    with pytest.raises(ValueError, match="unknown task"):
        oracle_guess("push_ball", 0.0)


@pytest.mark.parametrize(
    "task,theta,match",
    [
        ("push_bar", 0.5, r"outside the range of task 'push_bar': allowed \[-0.18, 0.18\]"),
        ("slide_brick", 0.1, r"outside the range of task 'slide_brick'"),
        ("open_box", "lifted", r"not a mode of task 'open_box': allowed \['lift', 'slide'\]"),
        ("push_bar", "abc", r"must be a number"),
    ],
)
def test_theta_outside_range_is_a_clear_error(envs, task, theta, match):
    with pytest.raises(ValueError, match=match):
        envs[task].reset(seed=0, options={"hidden": theta})
    with pytest.raises(ValueError, match=match):
        oracle_guess(task, theta)


def test_bad_reset_option_and_guess(envs):
    with pytest.raises(ValueError, match="unknown reset options \\['hiden'\\]"):
        envs["push_bar"].reset(seed=0, options={"hiden": 0.1})
    with pytest.raises(ValueError, match="not a mode of task 'turn_faucet'"):
        make_policy("turn_faucet", "left")
    env = envs["push_bar"]
    env.reset(seed=0)
    env.step(np.zeros(4))
    with pytest.raises(RuntimeError, match="freshly reset"):
        rollout(env, 0.0)


def test_even_frames_rerendered_from_recorded_states_match_live_renders(envs):
    """rollout(n_frames=T) renders recorded states afterwards: identical to rendering while running."""
    env = envs["slide_brick"]
    env.reset(seed=9, options={"hidden": 0.3})
    live = rollout(env, 0.16, frame_stride=1)
    env.reset(seed=9, options={"hidden": 0.3})
    even = rollout(env, 0.16, n_frames=6)
    assert even.length == live.length and even.success == live.success
    assert even.frame_steps[0] == 0 and even.frame_steps[-1] == live.length and len(even.frames) == 6
    for frame, step in zip(even.frames, even.frame_steps):
        assert np.array_equal(frame, live.frames[step]), f"frame at step {step} differs"


@pytest.mark.sim
def test_keep_renders_the_chosen_frames_and_keep_on_success_only_for_a_success():
    # the evaluation renders 8 of the 16 execution frames of a failure and none of a success's: the
    # simulation and the frames it renders are those of the full 16-frame rollout
    env = make_env("open_box")
    hidden = "lift"
    good, bad = oracle_guess("open_box", hidden), ("slide" if oracle_guess("open_box", hidden) == "lift" else "lift")
    keep = [0, 2, 4, 6, 8, 10, 12, 15]
    for guess in (good, bad):
        env.reset(seed=7, options={"hidden": hidden})
        full = rollout(env, guess, n_frames=16)
        env.reset(seed=7, options={"hidden": hidden})
        part = rollout(env, guess, n_frames=16, keep=keep, keep_on_success=[])
        assert (part.success, part.length) == (full.success, full.length)
        if full.success:
            assert part.frames.shape[0] == 0 and len(part.frame_steps) == 0
        else:
            np.testing.assert_array_equal(part.frames, full.frames[keep])
            np.testing.assert_array_equal(part.frame_steps, full.frame_steps[keep])
    assert {rollout_success(env, g, hidden) for g in (good, bad)} == {True, False}


def rollout_success(env, guess, hidden) -> bool:
    env.reset(seed=7, options={"hidden": hidden})
    return rollout(env, guess, render=False).success
