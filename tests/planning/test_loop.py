"""Planning modules and the replanning loop: rejection, attraction, retrieval over real encoder
features, refinement of the embedding only, the variants, the replans metric, and a real trial."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ise.eval.metrics import replans_summary
from ise.planning.refine import gaussian_init, refine_embeddings
from ise.planning.rejection import attract, pixel_l2, reject
from ise.planning.replanner import variant

torch.set_flush_denormal(True)


def test_reject_picks_the_candidate_farthest_from_every_failed_plan():
    failed = [np.zeros((2, 2)), np.full((2, 2), 10.0)]
    cands = np.stack([np.full((2, 2), 1.0), np.full((2, 2), 5.0), np.full((2, 2), 9.0)])
    pick, score = reject(cands, failed)
    assert pick == 1  # min distances 2, 10, 2
    assert np.allclose(score, [2.0, 10.0, 2.0])
    assert reject(cands, [])[0] == 0  # no failures yet: every candidate ties
    assert attract(cands, np.full((2, 2), 8.0))[0] == 2
    assert np.allclose(pixel_l2(cands[:1], cands), [[0.0, 8.0, 16.0]])


def test_variants_follow_the_spec_table():
    assert variant("avdc") == variant("avdc", 5)
    assert (variant("avdc").n, variant("avdc").belief, variant("avdc").select) == (1, "none", "first")
    assert (variant("ours").n, variant("ours").belief, variant("ours").select) == (2, "retrieval", "reject")
    assert variant("ours_refine").belief == "refine" and variant("ours_no_retrieval").belief == "none"
    assert variant("ours_no_rejection").n == 1 and variant("attract", 3).select == "attract"
    assert variant("ours", 4).n == 4
    assert (variant("ours_posterior").n, variant("ours_posterior").belief, variant("ours_posterior").select) == (
        2, "posterior", "reject") and variant("ours_posterior").reads_interactions
    with pytest.raises(ValueError, match="unknown variant 'ourz'"):
        variant("ourz")


def test_replans_summary_counts_unsolved_as_m_minus_1():
    s = replans_summary([0, 3, 13], [True, True, False], 14)
    assert s["replans_mean"] == pytest.approx(16 / 3) and s["unsolved"] == 1
    assert s["success_rate"] == pytest.approx(2 / 3)
    assert s["success_within_k"][0] == pytest.approx(1 / 3) and s["success_within_k"][3] == pytest.approx(2 / 3)
    assert s["success_within_k"][13] == pytest.approx(2 / 3)  # the unsolved trial never counts
    with pytest.raises(ValueError, match="be 13 when unsolved"):
        replans_summary([2], [False], 14)


def test_gaussian_init_matches_the_canonical_embeddings_moments():
    rng = np.random.default_rng(0)
    states = rng.normal(size=(50, 3)) * [1.0, 2.0, 0.5] + [1.0, -1.0, 0.0]
    draws = gaussian_init(states, 20_000, np.random.default_rng(1))
    assert np.allclose(draws.mean(0), states.mean(0), atol=0.05)
    assert np.allclose(np.cov(draws, rowvar=False), np.cov(states, rowvar=False), atol=0.1)


def _tiny_module(state_dim: int = 4):
    from ise.models.module import VideoDiffusionModule

    torch.manual_seed(0)
    unet = {"base_channels": 8, "channel_mult": (1, 2), "num_res_blocks": 1, "attention_levels": (1,),
            "state_dim": state_dim, "cond_dim": 16, "n_tasks": 5}
    # the loop's mechanics on a tiny random model: no guidance (one network call per step) and the plain
    # min-SNR weighting the refinement tests were written for (the library defaults are the trained recipe's)
    m = VideoDiffusionModule(unet, sampling_steps=3, data={"state": "pca", "encoder": "pixels", "resolution": 16},
                             guidance_scale=0.0, snr_floor=0.0)
    for p in m.ema.parameters():  # random weights everywhere, so the embedding changes the output
        if p.ndim > 1:
            torch.nn.init.normal_(p, std=0.05)
    return m.eval()


def test_refinement_moves_only_the_embeddings_and_lowers_their_loss():
    m = _tiny_module()
    before = [p.detach().clone() for p in m.ema.parameters()]
    video = torch.rand(1, 8, 3, 16, 16) * 2 - 1
    init = np.zeros((2, 4), np.float32)
    out, losses = refine_embeddings(m, video, 0, init, steps=60, lr=0.05, batch=4,
                                    generator=torch.Generator().manual_seed(0))
    assert out.shape == (2, 4) and not np.allclose(out, init)
    assert all(torch.equal(a, b) for a, b in zip(before, m.ema.parameters()))
    assert np.mean(losses[-10:]) < np.mean(losses[:10])


def _synthetic_embeddings(encoder, rng, n_objects=4, per_object=3):
    """An embeddings dict as `stages/encode.py` writes it, from random 16-frame videos (a test fixture)."""
    from ise.data.embeddings import build_task_embeddings

    import pandas as pd

    rows, videos = [], []
    for obj in range(n_objects):
        for a in range(per_object):
            rows.append({"task": "open_box", "object_id": obj, "attempt": a, "hidden": ["lift", "slide"][obj % 2],
                         "guess": "lift", "success": a == per_object - 1, "split": "train",
                         "key": f"open_box_{obj:05d}_{a:02d}", "seed": obj, "correct": a == per_object - 1})
            videos.append(rng.integers(0, 255, (8, 32, 32, 3), dtype=np.uint8))
    index = pd.DataFrame(rows)
    emb = build_task_embeddings(index, encoder.encode(np.stack(videos)), 4, encoder.distance)
    return emb, np.stack(videos)


def test_retriever_finds_the_entry_of_a_repeated_interaction():
    from ise.data.datamodule import model_states
    from ise.encoders import make_encoder
    from ise.planning.retrieval import Retriever

    rng = np.random.default_rng(0)
    enc = make_encoder("pixels")
    emb, videos = _synthetic_embeddings(enc, rng)
    states = model_states(emb, "pca")
    r = Retriever(emb, enc, states)
    p = r.probs(videos[4][None], tau=1e-3)  # entry 4 = object 1's second attempt
    assert p.argmax() == 4 and p[4] > 0.99
    got = r.sample(videos[4][None], 3, 1e-3, np.random.default_rng(0))
    row = list(emb["object_ids"]).index(1)
    assert np.allclose(got["states"], states[row]) and got["best_object_row"] == row
    assert np.allclose(np.linalg.norm(states, axis=1), 2.0)  # √k with k = 4: unit RMS per component


class _RecordingPlanner:
    """The real Planner, keeping what each plan call was conditioned on and what it returned."""

    def __init__(self, planner):
        self.inner, self.calls = planner, []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def sample(self, first, task, states, n, seed, which=None):
        out = self.inner.sample(first, task, states, n, seed, which)
        if which is None:  # a whole request (the memo asks for the candidates it lacks)
            low = np.stack([x.numpy() for x, _ in out])
            self.calls.append({"states": None if states is None else np.array(states), "low": low})
        return out


class _RecordingRetriever:
    """The real Retriever, keeping every sample it returned."""

    def __init__(self, retriever):
        self.inner, self.samples, self.queries = retriever, [], []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def sample(self, videos, n, tau, rng, first_frame=None, mask=None, combine="mean"):
        got = self.inner.sample(videos, n, tau, rng, first_frame, mask, combine)
        self.samples.append(got)
        self.queries.append((np.array(videos), combine))
        return got


def _tiny_context(task: str, kernel=pixel_l2):
    from ise.data.datamodule import model_states
    from ise.encoders import make_encoder
    from ise.envs import make_env
    from ise.params import ActionParams
    from ise.planning.planner import Planner
    from ise.planning.replanner import TaskContext
    from ise.planning.retrieval import Retriever

    rng = np.random.default_rng(0)
    enc = make_encoder("pixels")
    emb, _ = _synthetic_embeddings(enc, rng)
    states = model_states(emb, "pca")
    planner = _RecordingPlanner(Planner(_tiny_module(), None, bf16=False))
    env = make_env(task, image_size=64)
    return TaskContext(task, env, planner, _RecordingRetriever(Retriever(emb, enc, states)), states,
                       np.zeros((len(states), 8, 3, 16, 16), np.float32), ActionParams(), kernel)


@pytest.mark.sim
def test_one_trial_runs_the_loop_in_the_real_scene():
    """A tiny random model plans, the action module decodes, the real env executes (open box); rejection
    keeps the candidate farthest from the failed plans, and the plans are conditioned on the retrieved
    embeddings."""
    from ise.params import EvaluateParams
    from ise.planning.replanner import run_trial

    kernel_calls = []

    def kernel(candidates, videos):  # pixel L2, keeping what rejection compared
        d = pixel_l2(candidates, videos)
        kernel_calls.append({"candidates": candidates, "buffer": videos, "d": d})
        return d

    ctx = _tiny_context("open_box", kernel)
    p = EvaluateParams(max_attempts=6, refine_steps=2, match_layout=False)  # plain retrieval: states = entries
    refined = False
    try:
        for name in ("ours", "ours_posterior", "ours_refine", "avdc"):
            ctx.planner.calls.clear(), ctx.retriever.samples.clear(), ctx.retriever.queries.clear(), kernel_calls.clear()
            res = run_trial(ctx, variant(name), p, 200_000, "lift", record=True)
            att = res["attempts"]
            assert 1 <= len(att) <= 6 and res["replans"] == (len(att) - 1 if res["solved"] else 5)
            assert [a["n_candidates"] for a in att] == [1] + [variant(name).n] * (len(att) - 1)
            assert all(a["guess"] in ("lift", "slide") for a in att)
            assert all(not a["success"] for a in att[:-1]) and res["solved"] == att[-1]["success"]
            assert res["videos"][0]["candidates"].shape == (1, 8, 64, 64, 3)
            assert len(ctx.planner.calls) == len(att)
            selected = [c["low"][a["picked"]] for c, a in zip(ctx.planner.calls, att)]
            if variant(name).select == "reject":
                # rejection saw every earlier selected plan (B_P) and kept the candidate farthest from it
                assert len(kernel_calls) == len(att) - 1
                for k, call in enumerate(kernel_calls, start=1):
                    assert np.array_equal(call["candidates"], ctx.planner.calls[k]["low"])
                    assert np.array_equal(call["buffer"], np.stack(selected[:k]))
                    score = call["d"].min(axis=1)
                    assert att[k]["picked"] == int(np.argmax(score)) and score[att[k]["picked"]] == score.max()
                    assert np.allclose(att[k]["reject_score"], score)
                    if not np.isclose(score.min(), score.max()):  # distinct candidates: the far one was kept
                        assert score[att[k]["picked"]] > score.min()
            if name in ("ours", "ours_posterior"):
                # every later plan is conditioned on exactly the embeddings retrieval returned
                assert len(ctx.retriever.samples) == len(att) - 1
                # ours queries with the latest failed interaction; ours_posterior with all of them, oldest
                # first, the latest last (it splits each θ's mass over its entries)
                queries = ctx.retriever.queries
                for k, (videos, combine) in enumerate(queries, start=1):
                    if name == "ours":
                        assert len(videos) == 1 and combine == "mean"
                    else:  # the k failures so far, oldest first: each query extends the one before
                        assert len(videos) == k and combine == "posterior"
                        assert k == 1 or np.array_equal(videos[:-1], queries[k - 2][0])
                for k, got in enumerate(ctx.retriever.samples, start=1):
                    assert np.array_equal(ctx.planner.calls[k]["states"], got["states"])
                    rows = [ctx.retriever.object_row[int(ctx.retriever.entry_object[e])] for e in got["entries"]]
                    assert np.array_equal(got["states"], ctx.states[rows])
                    assert att[k]["retrieved_hidden"] == [str(h) for h in got["hidden"]]
                    assert att[k]["seconds"]["retrieve"] > 0
            if name == "avdc":
                assert all(c["states"] is None for c in ctx.planner.calls) and not kernel_calls
            if len(att) > 1 and name == "ours_refine":
                assert att[1]["seconds"]["refine"] > 0
                assert ctx.planner.calls[1]["states"] is not None and not ctx.retriever.samples
                # refine_shared (default): one refined embedding conditions both candidates
                st = ctx.planner.calls[1]["states"]
                assert st.shape[0] == 2 and np.array_equal(st[0], st[1])
                refined = True
        assert refined  # this seed's first attempt fails, so ours_refine refined at attempt 1
        # a trial whose first attempts fail (this seed, lift): ours_posterior's query grows by each failure
        ctx.retriever.queries.clear()
        res = run_trial(ctx, variant("ours_posterior"), p, 200_003, "lift")
        queries = ctx.retriever.queries
        assert len(res["attempts"]) >= 3 and [len(v) for v, _ in queries] == list(range(1, len(res["attempts"])))
        assert all(c == "posterior" for _, c in queries)
        assert all(np.array_equal(queries[k][0][:-1], queries[k - 1][0]) for k in range(1, len(queries)))
        # the same trial (same first attempt) refining one draw per candidate instead
        ctx.planner.calls.clear()
        res = run_trial(ctx, variant("ours_refine"), p.model_copy(update={"refine_shared": False, "max_attempts": 2}),
                        200_000, "lift")
        assert len(res["attempts"]) == 2
        st = ctx.planner.calls[1]["states"]
        assert st.shape[0] == 2 and not np.allclose(st[0], st[1])
    finally:
        ctx.env.close()


@pytest.fixture(scope="module")
def latent_policies(tiny_data, tmp_path_factory):
    """PEARL-AC and HiP-MDP-AC, tiny, trained on the tiny real collection's open box (the baselines' code)."""
    from ise.baselines.train import train_all
    from ise.params import BaselinesParams

    tiny = BaselinesParams(algos=["pearl_ac", "hipmdp_ac"], tasks=["open_box"], frame_dim=2, n_steps=20,
                           n_steps_per_epoch=10, batch_size=8, hidden_units=[16], n_contexts=2, infer_steps=5)
    out = tmp_path_factory.mktemp("latent_policies")
    train_all(tiny, tiny_data["raw"], tiny_data["emb"], out, 8, tracking=False)
    return {"baselines": out, "embeddings": tiny_data["emb"], "weights": None, "raw": tiny_data["raw"]}


@pytest.mark.sim
@pytest.mark.parametrize("name", ["pearl_ise", "hipmdp_ise"])
def test_an_ise_variant_plans_on_the_mapped_latent_of_its_earlier_attempts_only(latent_policies, name):
    """-ISE (issue 25): the latent-context policy's latent of the trial's failures so far, mapped by the map
    fitted on the training objects, conditions every candidate in place of retrieval; rejection as ours."""
    from ise.baselines.latent import fit_latent_map
    from ise.baselines.policy import build_latent_embedding
    from ise.constants import ISE_LATENTS
    from ise.data.datamodule import model_states
    from ise.data.embeddings import load_embeddings
    from ise.data.index import read_index
    from ise.encoders import make_encoder
    from ise.envs import make_env
    from ise.params import ActionParams, BaselinesParams, EvaluateParams
    from ise.planning.planner import Planner
    from ise.planning.replanner import TaskContext, run_trial
    from ise.planning.retrieval import Retriever

    paths = latent_policies
    emb = load_embeddings(paths["embeddings"] / "pixels" / "open_box.npz")
    index = read_index(paths["raw"] / "index.parquet")
    rows = index[index["task"] == "open_box"].reset_index(drop=True)
    states = model_states(emb, "pca")
    lat = build_latent_embedding(ISE_LATENTS[name], "open_box", paths, rows, states)
    n_train = int((np.asarray(emb["object_split"]) == "train").sum())
    assert lat.fit["n_objects"] == n_train and lat.weights.shape == (BaselinesParams().latent_dim + 1, 4)  # [z | 1] -> k
    # the ridge only shrinks: a weaker one fits the training objects at least as well (tiny data: more
    # latent dimensions than objects, so none at all would leave the normal equations singular)
    assert fit_latent_map(lat.policy, rows, emb, states, ridge=1e-6).fit["r2"] >= lat.fit["r2"] - 1e-9
    with pytest.raises(ValueError, match="has no latent"):
        build_latent_embedding("bc", "open_box", paths, rows, states)

    seen = []
    embed = lat.embed

    def spy(frame_feature, past):  # the real map, its inputs and outputs recorded
        out = embed(frame_feature, past)
        seen.append(([g for g, _ in past], out))
        return out

    lat.embed = spy
    enc = make_encoder("pixels")
    ctx = TaskContext("open_box", make_env("open_box", image_size=64), _RecordingPlanner(Planner(_tiny_module(), None, bf16=False)),
                      Retriever(emb, enc, states), states, np.zeros((len(states), 8, 3, 16, 16), np.float32), ActionParams(),
                      pixel_l2, latents={name: lat})
    try:
        res = run_trial(ctx, variant(name), EvaluateParams(max_attempts=4, match_layout=False), 200_000, "lift")
        att = res["attempts"]
        assert len(att) >= 2  # this seed's first attempt fails: the latent is read
        guesses = [a["guess"] for a in att]
        assert [g for g, _ in seen] == [guesses[:k] for k in range(1, len(att))]  # attempt k: the k before it
        for k, (_, state) in enumerate(seen, start=1):
            st = ctx.planner.calls[k]["states"]
            assert st.shape == (2, 4) and np.allclose(st, state[None])  # both candidates, the one mapped latent
            assert att[k]["n_candidates"] == 2 and "reject_score" in att[k]
        del ctx.latents[name]
        with pytest.raises(ValueError, match="needs its latent map"):
            run_trial(ctx, variant(name), EvaluateParams(max_attempts=2, match_layout=False), 200_000, "lift")
    finally:
        ctx.env.close()


@pytest.mark.sim
def test_the_masked_and_feature_kernels_reject_within_the_trials_scene():
    """masked_l2 compares only the task object's region of the trial's own scene (first-frame mask,
    dilated); features compares the encode stage's features; in a real trial rejection keeps the
    candidate farthest from the failed plans by the kernel evaluate.reject_kernel names."""
    from ise.params import EvaluateParams
    from ise.planning.rejection import FeatureKernel, MaskedL2, make_kernel
    from ise.planning.replanner import run_trial
    from ise.planning.step import observe

    ctx = _tiny_context("open_box", make_kernel("masked_l2", mask_dilate=1))
    try:
        scene = observe(ctx.env, 200_000, "lift")
        kernel = ctx.kernel.for_scene(scene)
        region = kernel.region(16, 16)
        assert 0 < region.sum() < 16 * 16 / 2  # the box, not the frame
        rng = np.random.default_rng(1)
        a, b = rng.uniform(-1, 1, (2, 1, 8, 3, 16, 16)).astype(np.float32)
        outside = b.copy()
        outside[..., ~region] = -a[..., ~region]  # differ only outside the region: the same distance
        assert np.allclose(kernel(a, b), kernel(a, outside)) and not np.allclose(pixel_l2(a, b), pixel_l2(a, outside))
        inside = b.copy()
        inside[..., region] = a[..., region]
        assert np.allclose(kernel(a, inside), 0.0, atol=1e-5)
        with pytest.raises(ValueError, match="for_scene"):
            MaskedL2(1)(a, b)

        p = EvaluateParams(max_attempts=4, match_layout=False)
        res = run_trial(ctx, variant("ours"), p, 200_000, "lift")
        failed = []
        for call, att in zip(ctx.planner.calls, res["attempts"]):
            if failed:
                score = kernel(call["low"], np.stack(failed)).min(axis=1)
                assert att["picked"] == int(np.argmax(score)) and np.allclose(att["reject_score"], score)
            failed.append(call["low"][att["picked"]])
        assert len(res["attempts"]) > 1  # this seed's first attempt fails: rejection ran

        feat = make_kernel("features", retriever=ctx.retriever)
        assert isinstance(feat, FeatureKernel)
        d = feat(a, np.concatenate([a, b]))
        assert d.shape == (1, 2) and np.isclose(d[0, 0], 0.0, atol=1e-5) and d[0, 1] > 0.01
        with pytest.raises(ValueError, match="Retriever"):
            make_kernel("features")

        # masked_features: the feature distance of the object's region only
        mf = make_kernel("masked_features", retriever=ctx.retriever, mask_dilate=1).for_scene(scene)
        assert np.allclose(mf(a, b), mf(a, outside), atol=1e-6)  # what differs outside the region is grey on both
        # equal features up to float32 rounding: the L2 of unit vectors, sqrt(2 - 2 a·b), has a rounding floor
        # of ~sqrt(eps) ≈ 3e-4 when the two come from different encoder batches (seen on an AVX-512 CPU)
        assert mf(a, inside)[0, 0] < 2e-3 and mf(a, b)[0, 0] > 0.01
        assert not np.allclose(feat(a, b), feat(a, outside))
        with pytest.raises(ValueError, match="Retriever"):
            make_kernel("masked_features")
    finally:
        ctx.env.close()


@pytest.mark.sim
@pytest.mark.parametrize("task", ["open_box", "push_bar"])
def test_the_faster_trial_loop_gives_the_old_loops_guesses(task, load_script):
    """The speed-up (variants together, attempt 0 shared, fewer frames rendered, calibration loaded
    once) leaves every attempt's guess, success, choice and retrieval as the old loop had them."""
    from ise.action import load_calibration
    from ise.envs.calibration import eval_hidden
    from ise.params import EvaluateParams
    from ise.planning.replanner import VARIANTS, run_trials

    bench = load_script("benchmarks/evaluate_speed.py")
    ctx = _tiny_context(task)
    # the old loop predates match_layout and refine_shared (it refines one draw per candidate)
    p = EvaluateParams(max_attempts=4, refine_steps=2, match_layout=False, refine_shared=False)
    # the old loop predates the policies, the -ISE variants' latent belief and ours_posterior's
    variants = [variant(name) for name, (belief, select) in VARIANTS.items()
                if select != "policy" and belief not in ("latent", "posterior")]
    try:
        for seed in (200_000, 200_001):
            hidden = eval_hidden(task, seed)
            old = {v.name: bench.old_run_trial(ctx, v, p, seed, hidden) for v in variants}
            ctx.calibration = load_calibration()
            new = run_trials(ctx, variants, p, seed, hidden)
            ctx.calibration = None
            for v in variants:
                assert bench.outcome(new[v.name]) == bench.outcome(old[v.name]), (seed, v.name)
                assert new[v.name]["replans"] == old[v.name]["replans"]
                assert new[v.name]["attempts"][0]["shared_by"] == len(variants)
            alone = run_trials(ctx, [variant("ours")], p, seed, hidden)["ours"]  # no other variant beside it
            assert bench.outcome(alone) == bench.outcome(old["ours"])
    finally:
        ctx.env.close()


def test_a_candidate_is_the_same_plan_whatever_n_it_is_asked_with():
    """Candidate i is sampled alone from row i of the seed's noise: the same bits in a request for any n
    (what lets sweep points share candidates), candidate 0 is the plan one batched call of one sample
    made before candidates were sampled alone, and ``which`` makes only the candidates asked for."""
    import torch

    from ise.models import MODE_PLAN
    from ise.planning.planner import Planner

    m = _tiny_module()
    planner = Planner(m, None, bf16=False, sampler={"steps": 2, "solver": "dpmpp", "spacing": "trailing",
                                                    "guidance_scale": 1.0})
    first = (np.random.default_rng(0).random((16, 16, 3)) * 255).astype(np.uint8)
    st = np.random.default_rng(1).normal(size=(3, 4)).astype(np.float32)
    three = [x for x, _ in planner.sample(first, 0, st, 3, seed=5)]
    two = [x for x, _ in planner.sample(first, 0, st[:2], 2, seed=5)]
    assert all(torch.equal(a, b) for a, b in zip(two, three[:2]))
    assert not torch.equal(three[0], three[1])  # each candidate its own noise
    (only,) = planner.sample(first, 0, st, 3, seed=5, which=[2])
    assert torch.equal(only[0], three[2])
    f0 = planner.to_model_frame(first)[None]
    batched = m.sample(f0, torch.zeros(1, dtype=torch.long), torch.as_tensor(st[:1]), torch.ones(1, dtype=torch.bool),
                       MODE_PLAN, generator=torch.Generator().manual_seed(5), net=planner.net, **planner.sampler)
    assert torch.equal(three[0][1:], batched[0].clamp(-1, 1)) and torch.equal(three[0][0], f0[0])
    plan = planner.plan(first, 0, st, 3, seed=5)
    assert plan["low"].shape == (3, 8, 3, 16, 16) and plan["frames"].shape == (3, 8, 16, 16, 3)
    assert np.array_equal(plan["low"][2], three[2])


def test_first_frame_noise_conditions_each_candidate_on_its_own_noisy_frame():
    """With ``first_noise`` each candidate is conditioned on its own noisy first frame, drawn from (seed, i):
    the same plan whatever n, other than without noise, its frame 0 the real frame; 0 is the noiseless
    planner exactly."""
    import torch

    from ise.planning.planner import Planner

    m = _tiny_module()
    sampler = {"steps": 2, "solver": "dpmpp", "spacing": "trailing", "guidance_scale": 1.0}
    first = (np.random.default_rng(0).random((16, 16, 3)) * 255).astype(np.uint8)
    st = np.random.default_rng(1).normal(size=(3, 4)).astype(np.float32)
    plain = [x for x, _ in Planner(m, None, sampler=sampler).sample(first, 0, st, 3, seed=5)]
    off = [x for x, _ in Planner(m, None, sampler=sampler, first_noise=0.0).sample(first, 0, st, 3, seed=5)]
    assert all(torch.equal(a, b) for a, b in zip(plain, off))
    noisy = Planner(m, None, sampler=sampler, first_noise=0.3)
    three = [x for x, _ in noisy.sample(first, 0, st, 3, seed=5)]
    two = [x for x, _ in noisy.sample(first, 0, st[:2], 2, seed=5)]
    assert all(torch.equal(a, b) for a, b in zip(two, three[:2]))
    f0 = noisy.to_model_frame(first)
    assert all(torch.equal(x[0], f0) for x in three)  # the plan starts at the real frame
    assert all(not torch.equal(a[1:], b[1:]) for a, b in zip(plain, three))  # conditioned on another frame
    c0, c1 = noisy.conditioning_frame(f0[None], 5, 0), noisy.conditioning_frame(f0[None], 5, 1)
    assert not torch.equal(c0, c1) and torch.equal(c0, noisy.conditioning_frame(f0[None], 5, 0))
    assert abs(float((c0 - f0).std()) - 0.3) < 0.03
    (only,) = noisy.sample(first, 0, st, 3, seed=5, which=[2])
    assert torch.equal(only[0], three[2])


def test_planner_samples_with_the_sampler_it_is_given():
    from ise.planning.planner import Planner

    m = _tiny_module()
    calls = []
    m.ema.register_forward_hook(lambda mod, args, out: calls.append(args[0].shape[0]))
    first = (np.random.default_rng(0).random((16, 16, 3)) * 255).astype(np.uint8)
    st = np.ones((1, 4), np.float32)
    default = Planner(m, None, bf16=False).plan(first, 0, st, 1, seed=0)
    assert calls == [1] * 3  # the model's DDIM: 3 steps, guidance off (its scale is 0)
    calls.clear()
    fast = Planner(m, None, bf16=False, sampler={"steps": 2, "solver": "dpmpp", "spacing": "trailing",
                                                 "guidance_scale": 1.0}).plan(first, 0, st, 1, seed=0)
    assert calls == [2] * 2  # 2 steps, each conditioned and null in one doubled batch
    assert not np.allclose(default["low"], fast["low"])
    again = Planner(m, None, bf16=False, sampler={"steps": 2, "solver": "dpmpp", "spacing": "trailing",
                                                  "guidance_scale": 1.0}).plan(first, 0, st, 1, seed=0)
    assert np.array_equal(fast["low"], again["low"])
    calls.clear()
    Planner(m, None, bf16=False, sampler={"steps": 3, "guidance_scale": 1.0, "guidance_steps": 1}).plan(
        first, 0, st, 1, seed=0)
    assert calls == [2, 1, 1]  # only the noisiest step guided


def _outcomes(res: dict) -> list[dict]:
    """A trial's attempts without their seconds and memo marks: what a memo must not change."""
    return [{k: v for k, v in a.items() if k not in ("seconds", "memo", "memo_plans")} for a in res["attempts"]]


@pytest.mark.sim
def test_the_memo_gives_the_same_trials_and_shares_what_points_have_in_common(tmp_path):
    """Plans and executions from the memo (ise.planning.memo) leave every attempt as computed; a second
    point that differs only in selection (Attract after Reject) reads attempt 0 and the plans of attempt 1
    from it instead of planning them again; another namespace shares nothing; a truncated entry is recomputed."""
    from ise.params import EvaluateParams
    from ise.planning.memo import Memo
    from ise.planning.replanner import run_trial

    ctx = _tiny_context("open_box")
    p = EvaluateParams(max_attempts=4, match_layout=False)
    try:
        plain = {name: run_trial(ctx, variant(name), p, 200_000, "lift") for name in ("ours", "attract")}
        assert len(plain["ours"]["attempts"]) > 1  # this seed's first attempt fails: attempt 1 exists
        ctx.memo = Memo(tmp_path, "ns")
        first = run_trial(ctx, variant("ours"), p, 200_000, "lift")
        n_first = sum(a["n_candidates"] for a in first["attempts"])
        assert _outcomes(first) == _outcomes(plain["ours"]) and ctx.memo.hits == {"plan": 0, "act": 0}
        assert ctx.memo.misses["plan"] == n_first
        assert not any("memo" in a for a in first["attempts"])
        ours_entries = sorted((tmp_path / "ns" / "plan").rglob("*.pkl"))  # one per candidate ours made
        assert len(ours_entries) == n_first
        second = run_trial(ctx, variant("attract"), p, 200_000, "lift")
        assert _outcomes(second) == _outcomes(plain["attract"])
        assert second["attempts"][0]["memo"] == ["plan", "act"]  # attempt 0 is every point's
        assert "plan" in second["attempts"][1]["memo"]  # the same retrieved states and noise: the same plans
        n_second = sum(a["n_candidates"] for a in second["attempts"])
        assert ctx.memo.misses["plan"] + ctx.memo.hits["plan"] == n_first + n_second
        assert ctx.memo.hits["plan"] == sum(a.get("memo_plans", 0) for a in second["attempts"])
        for c in ("sampler", "action", "execute"):  # a hit keeps the seconds of its computation
            assert second["attempts"][0]["seconds"][c] == first["attempts"][0]["seconds"][c]
        again = run_trial(ctx, variant("ours"), p, 200_000, "lift")
        assert all(a["memo"] == ["plan", "act"] for a in again["attempts"]) and _outcomes(again) == _outcomes(first)

        ctx.memo = Memo(tmp_path, "another")
        assert _outcomes(run_trial(ctx, variant("ours"), p, 200_000, "lift")) == _outcomes(first)
        assert ctx.memo.hits == {"plan": 0, "act": 0}
        entry = ours_entries[0]
        entry.write_bytes(entry.read_bytes()[:100])
        ctx.memo = Memo(tmp_path, "ns")
        assert _outcomes(run_trial(ctx, variant("ours"), p, 200_000, "lift")) == _outcomes(first)
        assert ctx.memo.misses["plan"] == 1 and ctx.memo.hits["plan"] == n_first - 1

        # n = 3 after n = 2: attempt 1 has the same history, so it finds n = 2's two candidates and makes
        # one; the trial is the one computed without the memo
        ctx.memo = None
        three = p.model_copy(update={"n_candidates": 3})
        plain3 = run_trial(ctx, variant("ours", 3), three, 200_000, "lift")
        ctx.memo = Memo(tmp_path, "ns")
        got3 = run_trial(ctx, variant("ours", 3), three, 200_000, "lift")
        assert _outcomes(got3) == _outcomes(plain3)
        assert got3["attempts"][1]["memo_plans"] == 2 and "plan" not in got3["attempts"][1].get("memo", [])
        # one candidate (ours_no_rejection) is ours' candidate 0 for as long as ours picked candidate 0
        assert run_trial(ctx, variant("ours_no_rejection"), p, 200_000, "lift")["attempts"][1]["memo_plans"] == 1
    finally:
        ctx.env.close()
