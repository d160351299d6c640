"""The latent-context baselines (issue 25): PEARL's context posterior is a product of Gaussians over the
attempts (permutation-invariant, the prior when empty), HiP-MDP's latent is inferred from the attempts
given; on the tiny real collection a tiny training of each, resuming, and a trial in the real scene that
hands the policy only the trial's earlier attempts."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ise.baselines.latent import ContextEncoder, OutcomeModel, context_item, infer_latents, scale_guess, unscale_guess
from ise.envs.spec import get_spec
from ise.params import BaselinesParams, EvaluateParams

TASKS = ("push_bar", "open_box")
F = 8  # encode.n_frames of the smoke params
TINY = BaselinesParams(algos=["pearl_ac", "hipmdp_ac"], tasks=list(TASKS), frame_dim=2, n_steps=20,
                       n_steps_per_epoch=10, batch_size=8, hidden_units=[16], n_contexts=2, infer_steps=5)


def test_the_pearl_posterior_is_a_product_of_gaussians_with_the_prior():
    torch.manual_seed(0)
    enc = ContextEncoder(5, 3, [8])
    ctx = torch.randn(1, 4, 5)
    mask = torch.ones(1, 4)
    mean, var = enc.posterior(ctx, mask)
    perm = enc.posterior(ctx[:, [2, 0, 3, 1]], mask)
    assert torch.allclose(mean, perm[0], atol=1e-6) and torch.allclose(var, perm[1], atol=1e-6)  # order-free
    out = enc.net(ctx[0])
    mu, v = out[:, :3], torch.nn.functional.softplus(out[:, 3:]) + 1e-4
    prec = 1 + (1 / v).sum(0)
    assert torch.allclose(var[0], 1 / prec, atol=1e-6) and torch.allclose(mean[0], (mu / v).sum(0) / prec, atol=1e-5)
    # masked items do not count; no item at all: the prior N(0, I)
    part = enc.posterior(ctx, torch.tensor([[1.0, 1.0, 0.0, 0.0]]))
    assert torch.allclose(part[0], enc.posterior(ctx[:, :2], torch.ones(1, 2))[0], atol=1e-6)
    prior = enc.posterior(ctx, torch.zeros(1, 4))
    assert torch.allclose(prior[0], torch.zeros(1, 3)) and torch.allclose(prior[1], torch.ones(1, 3))


def test_hipmdp_infers_w_from_the_attempts_it_is_given_only():
    torch.manual_seed(0)
    model = OutcomeModel(2, 1, True, 3, 4, [8])
    s = np.zeros((1, 2), np.float32)
    ctx = np.random.default_rng(0).normal(size=(1, 3, 5)).astype(np.float32)
    none = infer_latents(model, 1.0, "push_bar", s, ctx, np.zeros((1, 3), np.float32), steps=10)
    assert np.all(none == 0)  # no attempt yet: the prior's mode
    w = infer_latents(model, 1.0, "push_bar", s, ctx, np.ones((1, 3), np.float32), steps=10)
    w_perm = infer_latents(model, 1.0, "push_bar", s, ctx[:, [1, 2, 0]], np.ones((1, 3), np.float32), steps=10)
    assert np.abs(w).sum() > 0 and np.allclose(w, w_perm, atol=1e-5)
    w_two = infer_latents(model, 1.0, "push_bar", s, ctx, np.array([[1, 1, 0]], np.float32), steps=10)
    assert not np.allclose(w, w_two)  # the third attempt counts only when given


def test_guesses_map_onto_the_networks_scale_and_back():
    spec = get_spec("push_bar")
    assert scale_guess("push_bar", spec.guess_low) == -1.0 and scale_guess("push_bar", spec.guess_high) == 1.0
    assert unscale_guess("push_bar", 0.5)[0] == pytest.approx(spec.guess_low + 0.75 * (spec.guess_high - spec.guess_low))
    assert unscale_guess("push_bar", 3.0) == (spec.guess_high, True) and unscale_guess("push_bar", np.nan)[1]
    assert scale_guess("open_box", "slide") == 1 and unscale_guess("open_box", 1) == ("slide", False)
    item = context_item("open_box", "lift", np.arange(4))
    assert item.tolist() == [1.0, 0.0, 0.0, 1.0, 2.0, 3.0]


@pytest.fixture(scope="module")
def trained(tiny_data, tmp_path_factory):
    from ise.baselines.train import train_all

    out = tmp_path_factory.mktemp("latent")
    return out, train_all(TINY, tiny_data["raw"], tiny_data["emb"], out, F, tracking=False)


@pytest.mark.sim
def test_tiny_training_of_each_and_resume(trained, tiny_data):
    from ise.baselines.train import LATENT_FILE, load_trained, train_all

    out, metas = trained
    for algo in TINY.algos:
        for task in TASKS:
            m = metas[algo][task]
            assert m["n_transitions"] > 0 and m["guess_check"]["train"]["n"] > 0
            assert all(np.isfinite(v) for v in m["final_losses"].values()) and m["final_losses"]
            policy, spec, _ = load_trained(out, algo, task)
            g = policy.act(np.zeros(spec.frame_mean.shape, np.float32), [])["guess"]
            assert (get_spec(task).guess_low <= g <= get_spec(task).guess_high) if task == "push_bar" else g in ("lift", "slide")
    stamp = (out / "hipmdp_ac" / "open_box" / LATENT_FILE).stat().st_mtime_ns
    again = train_all(TINY, tiny_data["raw"], tiny_data["emb"], out, F, tracking=False)  # resumes: nothing retrained
    assert again == metas and (out / "hipmdp_ac" / "open_box" / LATENT_FILE).stat().st_mtime_ns == stamp


@pytest.mark.sim
@pytest.mark.parametrize("algo", TINY.algos)
@pytest.mark.parametrize("task", TASKS)
def test_a_trial_hands_the_policy_its_earlier_attempts_only(trained, tiny_data, algo, task):
    from ise.baselines.policy import build_policy_context, run_policy_trial
    from ise.envs.calibration import eval_hidden

    out, _ = trained
    ctx = build_policy_context(algo, task, {"baselines": out, "embeddings": tiny_data["emb"], "weights": None})
    seen = []
    act = ctx.model.act

    def spy(frame_feature, past):  # the real policy, its inputs recorded
        seen.append([g for g, _ in past])
        return act(frame_feature, past)

    ctx.model.act = spy
    try:
        seed = 200_000
        res = run_policy_trial(ctx, EvaluateParams(max_attempts=3), seed, eval_hidden(task, seed))
        guesses = [a["guess"] for a in res["attempts"]]
        assert seen == [guesses[:k] for k in range(len(guesses))]  # attempt k sees the k before it, nothing else
        assert all(not a["success"] for a in res["attempts"][:-1]) and res["solved"] == res["attempts"][-1]["success"]
    finally:
        ctx.env.close()
