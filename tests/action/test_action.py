"""Action Module: lifting and rigid fits on synthetic data, tracking a synthetic plan, one decoder per
task and its input checks, calibration fits, and (sim) a rendered ground-truth episode decoded back to
its guess."""

from __future__ import annotations

import os

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ise.action import (
    DECODERS,
    N_PLAN_FRAMES,
    apply_calibration,
    decode_plan,
    fit_calibration,
    get_decoder,
    load_calibration,
    track_body,
)
from ise.action.calibration import LinearReadout, ThresholdReadout
from ise.action.flow import match_translation
from ise.action.geometry import (
    apply_rigid,
    fit_rigid_reprojection,
    kabsch,
    lift,
    project,
    ransac_similarity,
    ray_plane,
    rigid_matrix,
)
from ise.constants import TASKS
from ise.envs.spec import get_spec
from ise.params import ActionParams

SIZE = 128


def camera(pos=(0.0, 1.3, 0.55), target=(0.0, 0.7, 0.03), fovy=45.0, size=SIZE) -> np.ndarray:
    """A 3×4 camera matrix in the suite's convention ([u·w, v·w, w] = P [X, 1], u right, v down)."""
    pos, target = np.asarray(pos, float), np.asarray(target, float)
    fwd = (target - pos) / np.linalg.norm(target - pos)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    rot = np.stack([right, down, fwd])  # camera x (right), y (down), z (forward) in world
    f = (size / 2) / np.tan(np.deg2rad(fovy) / 2)
    k = np.array([[f, 0, (size - 1) / 2], [0, f, (size - 1) / 2], [0, 0, 1]])
    return k @ np.hstack([rot, -rot @ pos[:, None]])


def box_points(rng, centre=(0.05, 0.7, 0.05), half=(0.06, 0.03, 0.04), n=200) -> np.ndarray:
    return np.asarray(centre) + rng.uniform(-1, 1, size=(n, 3)) * np.asarray(half)


# --- geometry ----------------------------------------------------------------------------------------


def test_lift_inverts_project_with_depth():
    rng = np.random.default_rng(0)
    cmat = camera()
    pts = box_points(rng)
    uv = project(pts, cmat)
    depth = pts @ cmat[2, :3] + cmat[2, 3]
    assert np.all(depth > 0)
    assert np.allclose(lift(uv, depth, cmat), pts, atol=1e-9)
    # a pixel's ray meets a plane through one of its points at that point
    normal = np.array([0.0, 1.0, 0.0])
    assert np.allclose(ray_plane(uv[0], cmat, pts[0], normal), pts[0], atol=1e-9)


def test_kabsch_recovers_a_rigid_motion_exactly():
    rng = np.random.default_rng(1)
    a = box_points(rng)
    m = rigid_matrix(np.array([0.2, -0.1, 0.3, 0.05, -0.02, 0.04]), a.mean(0))
    assert np.allclose(kabsch(a, apply_rigid(m, a)), m, atol=1e-9)
    with pytest.raises(ValueError, match="point sets"):
        kabsch(a[:2], a[:2])


@pytest.mark.parametrize("translation_only", [False, True])
def test_reprojection_fit_recovers_a_known_se3(translation_only):
    """Points, a known SE(3), projections → the 6-DoF fit finds the motion (within a few mm / mrad)."""
    rng = np.random.default_rng(2)
    cmat = camera()
    pts = box_points(rng)
    xi_true = np.array([0.0, 0.0, 0.0, 0.04, -0.02, 0.03]) if translation_only else \
        np.array([0.05, -0.08, 0.25, 0.04, -0.02, 0.03])
    moved = apply_rigid(rigid_matrix(xi_true, pts.mean(0)), pts)
    uv_next = project(moved, cmat)
    fit = fit_rigid_reprojection(pts, uv_next, cmat, translation_prior=1.0, translation_only=translation_only)
    assert fit.rms_px < 0.05
    rot_err = (Rotation.from_rotvec(fit.params[:3]) * Rotation.from_rotvec(xi_true[:3]).inv()).magnitude()
    assert rot_err < 2e-3
    assert np.linalg.norm(fit.params[3:] - xi_true[3:]) < 3e-3
    assert np.allclose(apply_rigid(fit.matrix, pts), moved, atol=5e-3)
    # warm-started at a tiny non-zero motion the fit still moves (scipy's trust region scales with ‖x0‖)
    warm = fit_rigid_reprojection(pts, uv_next, cmat, x0=np.full(6, 1e-12), translation_prior=1.0,
                                  translation_only=translation_only)
    assert np.linalg.norm(warm.params[3:] - xi_true[3:]) < 3e-3


def test_ransac_rejects_outliers():
    rng = np.random.default_rng(3)
    src = rng.uniform(0, 100, size=(100, 2))
    dst = src * 1.1 + [5.0, -3.0]
    dst[:25] += rng.uniform(10, 30, size=(25, 2))
    inl = ransac_similarity(src, dst, threshold=0.5, iters=100, rng=rng)
    assert inl[25:].all() and not inl[:25].any()


def test_template_search_finds_a_body_that_moved_further_than_its_size():
    rng = np.random.default_rng(4)
    bg = (rng.uniform(80, 120, size=(SIZE, SIZE, 3))).astype(np.uint8)
    a, b = bg.copy(), bg.copy()
    a[40:50, 30:42] = (30, 90, 200)
    b[55:65, 70:82] = (30, 90, 200)  # moved (40, 15) px: four times its width
    v, u = np.mgrid[40:50, 30:42]
    uv = np.stack([u.ravel(), v.ravel()], axis=1).astype(float)
    assert np.array_equal(match_translation(a, b, uv, radius=SIZE), [40.0, 15.0])


# --- tracking a synthetic plan ---------------------------------------------------------------------


def test_track_body_follows_a_synthetic_plan():
    """A flat-coloured block sliding on a textured plane facing the camera: the chained subgoals follow it."""
    rng = np.random.default_rng(5)
    cmat = camera(pos=(0.0, 1.0, 0.0), target=(0.0, 0.0, 0.0), fovy=60.0)  # looks along −y at the plane y = 0
    import cv2

    texture = cv2.GaussianBlur(rng.uniform(40, 220, size=(SIZE, SIZE, 3)).astype(np.uint8), (0, 0), 1.5)
    steps = np.array([[0, 0], [6, 2], [14, 5], [24, 9], [33, 12], [40, 12], [44, 10], [45, 8]])
    plan = np.repeat(texture[None], N_PLAN_FRAMES, axis=0)
    for t, (du, dv) in enumerate(steps):
        plan[t, 50 + dv:62 + dv, 30 + du:46 + du] = (200, 60, 40)
    mask = np.zeros((SIZE, SIZE), bool)
    mask[50:62, 30:46] = True
    depth = np.ones((SIZE, SIZE))  # the plane y = 0, 1 m in front of the camera
    track = track_body(plan, depth, mask, cmat, ActionParams(), translation_only=True)
    # within a pixel after 7 chained steps of up to 10 px each (the block is flat: its template fits
    # anywhere inside the block, and the flow's sub-pixel remainder carries the precision)
    assert np.abs(track.uv - track.uv[0] - steps).max() < 1.0
    assert np.abs(track.subgoals[:, 1]).max() < 0.01  # stays on the plane: depth does not drift


# --- entry point checks ----------------------------------------------------------------------------


def _inputs(n_frames=N_PLAN_FRAMES, size=SIZE):
    plan = np.zeros((n_frames, size, size, 3), np.uint8)
    depth = np.ones((size, size), np.float32)
    mask = np.zeros((size, size), bool)
    mask[60:70, 60:70] = True
    return plan, depth, mask, camera(size=size)


def test_decode_plan_rejects_bad_inputs_with_clear_errors():
    plan, depth, mask, cmat = _inputs()
    with pytest.raises(ValueError, match="8 frames"):
        decode_plan("open_box", plan[:7], depth, mask, cmat)
    with pytest.raises(ValueError, match="uint8"):
        decode_plan("open_box", plan.astype(np.float32), depth, mask, cmat)
    with pytest.raises(ValueError, match="depth must be"):
        decode_plan("open_box", plan, depth[:64], mask, cmat)
    with pytest.raises(ValueError, match="mask must be"):
        decode_plan("open_box", plan, depth, mask[:, :64], cmat)
    with pytest.raises(ValueError, match="mask is empty"):
        decode_plan("open_box", plan, depth, np.zeros_like(mask), cmat)
    with pytest.raises(ValueError, match="wrist_mask is empty"):
        decode_plan("open_box", plan, depth, mask, cmat, wrist_mask=np.zeros_like(mask))
    with pytest.raises(ValueError, match="tracks the robot wrist"):
        decode_plan("push_bar", plan, depth, mask, cmat)
    with pytest.raises(ValueError, match="tracks the robot wrist"):
        decode_plan("slide_brick", plan, depth, mask, cmat)
    with pytest.raises(ValueError, match="pass goal="):
        decode_plan("push_bar", plan, depth, mask, cmat, wrist_mask=mask)
    with pytest.raises(ValueError, match="goal must be"):
        decode_plan("push_bar", plan, depth, mask, cmat, wrist_mask=mask, goal=np.zeros(2))
    with pytest.raises(ValueError, match="cmat"):
        decode_plan("open_box", plan, depth, mask, cmat[:, :3])
    with pytest.raises(ValueError, match="unknown task"):
        decode_plan("stack_cups", plan, depth, mask, cmat)


def test_every_task_has_a_decoder_that_declares_its_inputs():
    assert tuple(DECODERS) == TASKS + ("open_door",)  # the suite's five in order, then the extra task that has one
    plan, depth, mask, cmat = _inputs()
    goal = np.array([0.0, 0.88, 0.02])
    for task in DECODERS:
        dec = get_decoder(task)
        assert dec.task == task and dec.wrist in ("required", "fallback")
        assert isinstance(dec.readout, LinearReadout if get_spec(task).continuous else ThresholdReadout)
        if dec.wrist == "required":
            with pytest.raises(ValueError, match=rf"task '{task}' tracks the robot wrist: pass wrist_mask="):
                decode_plan(task, plan, depth, mask, cmat, goal=goal)
        else:  # the wrist is optional
            assert dec.check(plan, depth, mask, cmat, goal=goal).wrist_mask is None
        if dec.goal is not None:
            with pytest.raises(ValueError, match=rf"task '{task}' .*: pass goal=env.visible_state\(\)\['goal'\]"):
                decode_plan(task, plan, depth, mask, cmat, wrist_mask=mask)
        else:  # a goal is ignored
            assert dec.check(plan, depth, mask, cmat, wrist_mask=mask, goal=goal).goal is None
    # what each task declares (a decoder that stopped declaring an input would pass the loop above)
    assert [t for t in DECODERS if DECODERS[t].wrist == "required"] == ["push_bar", "pick_bar", "slide_brick"]
    assert [t for t in DECODERS if DECODERS[t].goal] == ["push_bar"]
    with pytest.raises(ValueError, match="no action decoder for task 'stack_cups'"):
        get_decoder("stack_cups")


def test_committed_calibration_reads_what_each_decoder_reads():
    """ise/action/calibration.json has every task, fitted for the features its decoder's read-out names."""
    calib = load_calibration()
    assert set(calib) == set(TASKS)
    for task in TASKS:
        r, c = get_decoder(task).readout, calib[task]
        if isinstance(r, LinearReadout):
            assert (c["features"], c["regime"], c["split"]) == (list(r.features), r.regime, r.split), task
            assert ("precise" in c) == (r.precise is not None), task
            if r.precise is not None:
                assert (c["precise"]["features"], c["precise"]["agree"]) == (list(r.precise.features), r.precise.agree)
            for regime in ("early", "late"):
                assert len(c[regime]["coef"]) == len(r.features), (task, regime)
        else:
            assert c["feature"] == r.feature and c.get("still", {}).get("feature", r.wrist) == r.wrist, task
            assert {c["above"], c["below"]} == set(get_spec(task).modes), task


# --- calibration -----------------------------------------------------------------------------------


def test_calibration_fits_lines_per_regime_and_measures_signs():
    x = np.linspace(-0.1, 0.1, 21)
    feats = [{"offset": v, "contact_frame": 3.0} for v in x] + [{"offset": v, "contact_frame": 1.0} for v in x]
    guesses = list(0.9 * x + 0.01) + list(1.2 * x - 0.02)
    cal = fit_calibration("pick_bar", feats, guesses)
    assert cal["late"]["coef"][0] == pytest.approx(0.9) and cal["early"]["coef"][0] == pytest.approx(1.2)
    assert apply_calibration("pick_bar", {"offset": 0.05, "contact_frame": 4.0}, cal) == pytest.approx(0.055)
    # push bar reads more features (approach direction, where in the view): coefficients fitted jointly
    rng = np.random.default_rng(0)
    extra = {n: rng.normal(size=42) for n in ("approach_cos", "bar_x", "bar_y", "wrist_u", "wrist_v")}
    feats = [{**f, **{n: float(v[i]) for n, v in extra.items()}} for i, f in enumerate(feats)]
    guesses = [g + 0.03 * extra["approach_cos"][i] - 0.01 * extra["wrist_u"][i] for i, g in enumerate(guesses)]
    cal = fit_calibration("push_bar", feats, guesses)
    assert cal["features"][:2] == ["offset", "approach_cos"]
    assert cal["late"]["coef"] == pytest.approx([0.9, 0.03, 0, 0, -0.01, 0], abs=1e-9)
    assert cal["early"]["coef"] == pytest.approx([1.2, 0.03, 0, 0, -0.01, 0], abs=1e-9)
    # slide brick: the hand's read-out decides where it agrees with the brick's within `agree`, the
    # brick's otherwise (a hand track lost on its retreat step)
    names = [f"x_{t}" for t in range(N_PLAN_FRAMES)] + [f"direct_x_{t}" for t in range(1, N_PLAN_FRAMES)]
    feats, guesses = [], []
    for i in range(60):
        g = 0.13 + 0.001 * i
        f = {n: float(v) for n, v in zip(names, rng.normal(size=len(names)))}
        f.update(x_7=4.0 * g, wrist_x=5.4 * g - 0.2, wrist_z=float(rng.normal()), peak_frame=float(3 + i % 3))
        feats.append(f)
        guesses.append(g)
    cal = fit_calibration("slide_brick", feats, guesses)
    assert cal["precise"]["features"] == ["wrist_x", "wrist_z"] and cal["precise"]["agree"] == 0.005
    probe = {**feats[30], "x_7": 4.0 * 0.162}  # the brick reads 0.162, the hand 0.160: they agree
    assert apply_calibration("slide_brick", probe, cal) == pytest.approx(0.160, abs=1e-6)
    probe["wrist_x"] = 5.4 * 0.19 - 0.2  # the hand reads 28 mm off the brick: the brick's reading
    assert apply_calibration("slide_brick", probe, cal) == pytest.approx(0.162, abs=1e-6)
    # discrete: which mode lies above the threshold is fitted, in either orientation
    for sign in (1.0, -1.0):
        f = [{"dx": sign * v, "handle_motion": 0.1} for v in (-0.1, -0.08, 0.09, 0.12)]
        cal = fit_calibration("turn_faucet", f, ["close", "close", "open", "open"])
        assert cal["above"] == ("open" if sign > 0 else "close")
        assert apply_calibration("turn_faucet", {"dx": sign * 0.1, "handle_motion": 0.1}, cal) == "open"


# --- a rendered ground-truth episode ---------------------------------------------------------------


@pytest.mark.sim
@pytest.mark.parametrize("task,theta", [("open_box", "lift"), ("open_box", "slide"), ("pick_bar", 0.1),
                                        ("slide_brick", 0.3)])
def test_rendered_ground_truth_episode_decodes_to_its_guess(task, theta, load_script):
    os.environ.setdefault("MUJOCO_GL", "egl")
    from ise.encoders import subsample_indices
    from ise.envs import make_env, oracle_guess, rollout

    env = make_env(task)
    try:
        guess = oracle_guess(task, theta)
        env.reset(seed=100_003, options={"hidden": theta})
        obs = env.observe("object")
        wrist = env.render_segmentation("wrist")
        result = rollout(env, guess, n_frames=16)
        assert result.success
        plan = result.frames[subsample_indices(16, N_PLAN_FRAMES)]
        assert np.array_equal(plan[0], obs["rgb"])
        goal = env.visible_state().get("goal")
        decoded = decode_plan(task, plan, obs["depth"], obs["mask"], obs["cmat"], wrist_mask=wrist, goal=goal)
    finally:
        env.close()
    assert decoded.subgoals.shape == (N_PLAN_FRAMES, 3)
    # the decoder times itself (the runtime table reads it); how fast is benchmarks/action.py's to measure, not a
    # test's on a shared machine (this bound once failed at 2.05 s with an evaluation beside)
    assert decoded.seconds["total"] > 0 and decoded.seconds["total"] >= max(v for k, v in decoded.seconds.items() if k != "total")
    if isinstance(guess, str):
        assert decoded.guess == guess
    else:
        # inside the success tolerance (reports/calibration/summary.json: pick 0.075, brick 0.005); slide
        # brick's constants are fitted on frames degraded to the plans' 32² (calibration.json's fit_resolution:
        # held-out native MAE 2.5 mm, degraded 2.8 mm), so its bound is the tolerance itself, at both
        bound = {"pick_bar": 0.02, "slide_brick": 0.005}[task]
        assert abs(decoded.guess - guess) < bound
        if task == "slide_brick":  # degraded as benchmarks/action.py fits it
            blurred = load_script("benchmarks/action.py").degrade(plan, 32)
            again = decode_plan(task, blurred, obs["depth"], obs["mask"], obs["cmat"], wrist_mask=wrist,
                                goal=goal)
            assert abs(again.guess - guess) < bound


def test_contact_frame_is_read_from_frame_one_so_a_generated_plans_offset_is_not_contact():
    from ise.action.tasks._bars import MOVE_EPS, contact_frame

    still = np.zeros((8, 3))
    moving = still.copy()
    moving[4:, 0] = [0.03, 0.07, 0.12, 0.18]  # the bar moves from frame 4 on: contact at frame 3
    assert contact_frame(moving) == 3
    # a generated plan: frames 1.. the generator's, the bar a generator pixel (1.5 cm) off frame 0's
    generated = moving.copy()
    generated[1:, 1] += 1.5 * MOVE_EPS
    assert contact_frame(generated) == 3
    assert contact_frame(generated, reference=0) == 1  # the rule before: the offset read as contact
    assert contact_frame(still) == 7  # never moves: the last frame
    early = still.copy()
    early[2:, 0] = 0.05  # moved by frame 2: contact at frame 1, the earliest
    assert contact_frame(early) == 1
