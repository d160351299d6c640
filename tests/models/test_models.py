"""Video model: shape contracts, the v-target and schedule, a pinned sample, overfitting, frozen-net gradients."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ise.models import MODE_IDENTIFY, MODE_PLAN
from ise.models.diffusion import VideoDiffusion
from ise.models.unet import UNetConfig, VideoUNet
from ise.models.upsampler import Upsampler

torch.set_flush_denormal(True)  # as training does (ise.train): denormals make CPU steps crawl

TINY = UNetConfig(base_channels=8, channel_mult=(1, 2), num_res_blocks=1, attention_levels=(1,), state_dim=12,
                  cond_dim=16, n_tasks=5)


def _randomised(net):
    """Random weights everywhere: the zero-initialised output layers would hide the conditioning."""
    for p in net.parameters():
        if p.ndim > 1:
            torch.nn.init.normal_(p, std=0.05)
    return net


def _batch(b=2, r=8, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(b, 7, 3, r, r, generator=g), torch.randn(b, 3, r, r, generator=g),
            torch.randint(0, 5, (b,), generator=g), torch.randn(b, 12, generator=g))


def test_unet_shapes_and_input_checks():
    torch.manual_seed(0)
    net = VideoUNet(TINY)
    x, first, task, state = _batch()
    t = torch.tensor([0, 99])
    v = net(x, first, t, task, state, torch.tensor([True, False]), torch.tensor([MODE_PLAN, MODE_IDENTIFY]))
    assert v.shape == x.shape
    assert net(x, first, t, task).shape == x.shape  # null state and null mode
    with pytest.raises(ValueError, match="first frame must be"):
        net(x, first[:, :, :4], t, task)
    with pytest.raises(ValueError, match="7 frames"):
        net(x[:, :5], first, t, task)
    assert Upsampler(8)(torch.rand(1, 8, 3, 8, 8) * 2 - 1).shape == (1, 8, 3, 32, 32)


def test_paper_config_is_the_spec_architecture():
    cfg = UNetConfig.paper()
    assert (cfg.base_channels, cfg.channel_mult, cfg.num_res_blocks) == (128, (1, 2, 3, 4), 2)


def test_schedule_is_the_cosine_schedule_and_v_target_matches_the_formula():
    d = VideoDiffusion(100)
    # Nichol & Dhariwal 2021: f(t) = cos²((t/T + s)/(1 + s) · π/2), β_t = min(1 − f(t+1)/f(t), 0.999)
    f = lambda t: math.cos((t / 100 + 0.008) / 1.008 * math.pi / 2) ** 2  # noqa: E731
    betas = np.array([min(1 - f(i + 1) / f(i), 0.999) for i in range(100)])
    assert np.allclose(d.alphas_cumprod.numpy(), np.cumprod(1 - betas), atol=1e-6)
    g = torch.Generator().manual_seed(1)
    x0, eps = torch.randn(3, 7, 3, 4, 4, generator=g), torch.randn(3, 7, 3, 4, 4, generator=g)
    t = torch.tensor([0, 50, 99])
    a = d.alphas_cumprod[t].reshape(3, 1, 1, 1, 1)
    assert torch.allclose(d.v_target(x0, t, eps), a.sqrt() * eps - (1 - a).sqrt() * x0)
    xt = d.q_sample(x0, t, eps)
    assert torch.allclose(xt, a.sqrt() * x0 + (1 - a).sqrt() * eps)
    # x_0 = √ᾱ x_t − √(1−ᾱ) v recovers the clean video exactly
    assert torch.allclose(a.sqrt() * xt - (1 - a).sqrt() * d.v_target(x0, t, eps), x0, atol=1e-5)
    snr = a.flatten() / (1 - a.flatten())
    assert torch.allclose(d.snr_weight(t), torch.clamp(snr, max=5.0) / (snr + 1))


def test_fixed_seed_sample_is_pinned():
    torch.manual_seed(0)
    net = _randomised(VideoUNet(TINY)).eval()
    _, first, task, state = _batch(b=2)
    d = VideoDiffusion(100, 25)
    out = d.sample(lambda x, t: net(x, first, t, task, state, None, torch.full((2,), MODE_PLAN)),
                   (2, 7, 3, 8, 8), torch.Generator().manual_seed(0))
    again = d.sample(lambda x, t: net(x, first, t, task, state, None, torch.full((2,), MODE_PLAN)),
                     (2, 7, 3, 8, 8), torch.Generator().manual_seed(0))
    assert torch.equal(out, again)
    assert out.shape == (2, 7, 3, 8, 8)
    assert float(out.sum()) == pytest.approx(PINNED_SUM, abs=1e-2)
    assert float(out.abs().mean()) == pytest.approx(PINNED_ABS_MEAN, abs=1e-4)


PINNED_SUM = 398.6195  # reference run of this test (torch 2.13 CPU, fp32)
PINNED_ABS_MEAN = 0.907386


def test_loss_falls_when_overfitting_one_batch():
    torch.manual_seed(0)
    net = VideoUNet(TINY)
    d = VideoDiffusion(100)
    x, first, task, state = _batch(b=4)
    x = torch.tanh(x)
    g = torch.Generator().manual_seed(3)
    t_eval, n_eval = torch.randint(0, 100, (4,), generator=g), torch.randn(x.shape, generator=g)

    def fn(xt, t):
        return net(xt, first, t, task, state, None, torch.full((4,), MODE_PLAN))

    before = float(d.loss(fn, x, t_eval, n_eval).mean())
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    for _ in range(150):
        loss = d.loss(fn, x).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    after = float(d.loss(fn, x, t_eval, n_eval).mean())
    assert after < 0.5 * before, (before, after)


def test_frozen_network_passes_gradients_only_to_the_embedding():
    """What refinement needs: Adam on the state embedding alone, through the frozen identification net."""
    torch.manual_seed(0)
    net = _randomised(VideoUNet(TINY)).requires_grad_(False)
    d = VideoDiffusion(100)
    x, first, task, _ = _batch(b=1)
    e = torch.nn.Parameter(torch.randn(1, 12))
    loss = d.loss(lambda xt, t: net(xt, first, t, task, e, torch.tensor([True]), torch.tensor([MODE_IDENTIFY])),
                  x, torch.tensor([40])).mean()
    loss.backward()
    assert e.grad is not None and float(e.grad.abs().sum()) > 0
    assert all(p.grad is None for p in net.parameters())
    # and with the null token instead of e, e gets no gradient
    e.grad = None
    d.loss(lambda xt, t: net(xt, first, t, task, e, torch.tensor([False]), torch.tensor([MODE_IDENTIFY])),
           x, torch.tensor([40])).mean().backward()
    assert e.grad is None or float(e.grad.abs().sum()) == 0


def test_sampling_weights_balance_tasks_and_successes():
    from ise.data.datamodule import sampling_weights

    task = np.array([0] * 8 + [1] * 2)
    success = np.array([True, False, False, False, False, False, False, False, True, False])
    assert sampling_weights(task, success, False, None) is None
    w = sampling_weights(task, success, True, None)
    assert np.allclose(w, 1.0 / np.bincount(task)[task])  # each task's weights sum to 1
    w = sampling_weights(task, success, True, 0.25)
    assert np.isclose(w.sum(), 2.0)
    assert np.isclose(w[(task == 0) & success].sum(), 0.25)  # the one success of task 0
    assert np.isclose(w[(task == 1) & success].sum(), 0.25)
    assert np.allclose(w[(task == 0) & ~success], 0.75 / 7)
    w = sampling_weights(task, success, False, 0.5)  # over all clips
    assert np.isclose(w[success].sum(), 0.5)
    only = sampling_weights(np.zeros(3, int), np.ones(3, bool), True, 0.25)  # no failures: all weight stays
    assert np.allclose(only, 1 / 3)


def test_task_shares_give_the_named_task_its_share_and_split_the_rest():
    from ise.data.datamodule import sampling_weights

    # the door's joint model: task 6 (open_door) at 40 %, the suite's five split 60 %
    task = np.array([0] * 10 + [1] * 4 + [2] * 6 + [3] * 2 + [4] * 2 + [6] * 4)
    success = np.arange(len(task)) % 2 == 0
    w = sampling_weights(task, success, True, 0.5, {6: 0.4})
    assert np.isclose(w.sum(), 1.0)
    assert np.isclose(w[task == 6].sum(), 0.4)
    for k in range(5):
        assert np.isclose(w[task == k].sum(), 0.12)
    # within a task the success share holds as without shares
    assert np.isclose(w[(task == 6) & success].sum(), 0.2)
    plain = sampling_weights(task, success, True, 0.5)
    assert np.allclose(w[task == 0] / w[task == 0].sum(), plain[task == 0] / plain[task == 0].sum())
    assert np.isclose(sampling_weights(task, success, True, None, {k: 1 / 6 for k in (0, 1, 2, 3, 4, 6)}).sum(), 1.0)
    with pytest.raises(ValueError, match="balance_tasks"):
        sampling_weights(task, success, False, 0.5, {6: 0.4})
    with pytest.raises(ValueError, match="no training clips"):
        sampling_weights(task, success, True, 0.5, {5: 0.4})
    with pytest.raises(ValueError, match="sum to"):
        sampling_weights(task, success, True, 0.5, {6: 0.7, 0: 0.5})


def test_state_skip_starts_at_zero_and_learns_only_where_the_state_is_kept():
    import dataclasses

    torch.manual_seed(0)
    plain = _randomised(VideoUNet(TINY))
    skip = VideoUNet(dataclasses.replace(TINY, state_skip=True))
    missing = skip.load_state_dict(plain.state_dict(), strict=False).missing_keys
    assert sorted(missing) == ["state_skip.bias", "state_skip.weight"]
    x, first, task, state = _batch()
    t, keep, mode = torch.tensor([10, 60]), torch.tensor([True, False]), torch.tensor([MODE_PLAN, MODE_PLAN])
    out = skip(x, first, t, task, state, keep, mode)
    assert torch.equal(out, plain(x, first, t, task, state, keep, mode))  # zero-init: the same function
    out.square().mean().backward()
    g = skip.state_skip.weight.grad
    assert g is not None and float(g.abs().sum()) > 0
    # the sample whose state is dropped (null token) contributes nothing to the skip's gradient
    skip.zero_grad()
    skip(x[1:], first[1:], t[1:], task[1:], state[1:], keep[1:], mode[1:]).square().mean().backward()
    assert float(skip.state_skip.weight.grad.abs().sum()) == 0


FRAMES = UNetConfig(base_channels=8, channel_mult=(1, 2), num_res_blocks=1, attention_levels=(1,), state_dim=12,
                    n_tasks=5, network="frames2d")


def test_frames2d_network_contract_and_conditioning_path():
    from ise.models.unet import make_network

    torch.manual_seed(0)
    net = _randomised(make_network(FRAMES)).eval()
    x, first, task, state = _batch()
    t = torch.tensor([3, 90])
    mode = torch.tensor([MODE_PLAN, MODE_PLAN])
    v = net(x, first, t, task, state, None, mode)
    assert v.shape == x.shape
    # a masked-out state is exactly the null embedding; a different state changes the prediction
    off = torch.tensor([False, False])
    assert torch.equal(net(x, first, t, task, state, off, mode), net(x, first, t, task, None, None, mode))
    assert not torch.allclose(net(x, first, t, task, state + 1, None, mode), v)
    with pytest.raises(ValueError, match="first frame must be"):
        net(x, first[:, :, :4], t, task)
    with pytest.raises(ValueError, match="state_skip is a unet3d option"):
        make_network(UNetConfig(state_dim=12, network="frames2d", state_skip=True))
    with pytest.raises(ValueError, match="unknown network"):
        make_network(UNetConfig(state_dim=12, network="unet4d"))


def test_guide_decodes_the_state_back_into_the_pixels_video_it_encodes():
    from dataclasses import replace

    from ise.data.embeddings import fit_pca, pca_basis, project
    from ise.data.datamodule import model_states
    from ise.models.unet import make_network

    cfg = replace(FRAMES, guide=True, guide_size=4, state_dim=6)
    net = make_network(cfg)
    d = 8 * 4 * 4 * 3
    rng = np.random.default_rng(0)
    # pixels features that live in a 6-d subspace: the PCA reconstruction is then exact up to the norm
    basis = rng.standard_normal((6, d)).astype(np.float32)
    raw = (0.5 + 0.05 * rng.standard_normal((41, 6)) @ basis).astype(np.float32)  # odd: the median is one of them
    pca = fit_pca(raw, 6)
    emb = {"raw": raw, "split": np.array(["train"] * 41), "pca_mean": pca.mean_.astype(np.float32),
           "pca_components": pca.components_.astype(np.float32), "canonical_pca": project(pca, raw)}
    mean, comp, scale = pca_basis(emb)
    net.set_guide_basis(2, mean, comp, scale)
    states = torch.as_tensor(model_states(emb, "pca"))
    task = torch.full((41,), 2)
    g = net.guide(task, states, None, (4, 4)).flatten(1, 2)
    want = torch.as_tensor(raw).reshape(41, 8, 4, 4, 3).permute(0, 1, 4, 2, 3).reshape(41, 24, 4, 4) * 2 - 1
    norms = np.linalg.norm((raw - mean) @ comp.T, axis=1)
    exact = np.abs(norms - scale) < 1e-3 * scale  # objects whose projection has the median norm
    assert exact.any() and torch.allclose(g[exact], want[exact], atol=1e-4)
    # the others differ only by the norm the L2-normalised state divides out
    assert (g - want).abs().mean() < 0.05 * (want - want.mean(0)).abs().mean() + 0.05
    # the null state gives zeros; a guide of the wrong size is refused with what it needs
    assert torch.equal(net.guide(task, states, torch.zeros(41, dtype=torch.bool), (4, 4)), torch.zeros(41, 8, 3, 4, 4))
    assert torch.equal(net.guide(task, None, None, (4, 4)), torch.zeros(41, 8, 3, 4, 4))
    with pytest.raises(ValueError, match="pixels"):
        net.set_guide_basis(0, mean[:10], comp[:, :10], scale)
    # in both networks the guide reaches the output, differentiably (refinement optimises e through it)
    x, first = torch.randn(2, 7, 3, 8, 8), torch.randn(2, 3, 8, 8)
    for network in (net, make_network(replace(TINY, guide=True, guide_size=4, state_dim=6))):
        network.set_guide_basis(2, mean, comp, scale)
        e = states[:2].clone().requires_grad_(True)
        _randomised(network)
        out = network(x, first, torch.tensor([50, 50]), task[:2], e, None, torch.tensor([MODE_PLAN, MODE_PLAN]))
        out.sum().backward()
        assert e.grad is not None and e.grad.abs().sum() > 0


def test_guided_sampling_in_one_batched_call_equals_separate_calls():
    from dataclasses import asdict

    from ise.models.module import VideoDiffusionModule

    torch.manual_seed(0)
    unet = {k: v for k, v in asdict(TINY).items()}
    m = VideoDiffusionModule(unet, guidance_scale=1.5, sampling_steps=4).eval()
    _randomised(m.ema)
    _, first, task, state = _batch(b=2)
    batched = m.sample(first, task, state, None, MODE_PLAN, generator=torch.Generator().manual_seed(3),
                       solver="ddim", spacing="leading")  # as the hand-written loop below
    net, modes = m.ema, torch.full((2,), MODE_PLAN)
    separate = m.diffusion.sample(lambda x, t: net(x, first, t, task, state, None, modes), batched.shape,
                                  torch.Generator().manual_seed(3), "cpu",
                                  lambda x, t: net(x, first, t, task, None, None, modes), 1.5)
    assert torch.allclose(batched, separate, atol=1e-4)
    unguided = m.sample(first, task, state, None, MODE_PLAN, generator=torch.Generator().manual_seed(3),
                        guidance_scale=0.0, solver="ddim", spacing="leading")
    # guidance changes the plan, by far more than batching's rounding
    assert (batched - unguided).abs().max() > 10 * (batched - separate).abs().max()


def _gaussian_v(diff: VideoDiffusion, sigma: float):
    """The exact v-prediction for data x0 ~ N(0, σ² I): E[x0 | x_t] = √ᾱ σ² x_t / (ᾱ σ² + 1 − ᾱ)."""
    def v(x, t):
        a = diff.alphas_cumprod[t].reshape(-1, *([1] * (x.ndim - 1)))
        x0 = a.sqrt() * sigma ** 2 * x / (a * sigma ** 2 + 1 - a)
        return (a.sqrt() * x - x0) / (1 - a).sqrt()
    return v


def test_samplers_solve_the_probability_flow_of_gaussian_data():
    # For Gaussian data x0 ~ N(0, σ²) the probability-flow ODE from x_t0 = z ends at
    # x0 = σ z / √(ᾱ_t0 σ² + 1 − ᾱ_t0) exactly, so what is left is the sampler's discretisation error.
    from ise.models.diffusion import make_scheduler

    diff, sigma = VideoDiffusion(100, 25), 0.3
    shape = (4, 2, 3, 4, 4)
    z = torch.randn(shape, generator=torch.Generator().manual_seed(0))

    def err(steps, solver):
        sched = make_scheduler(100, solver, "trailing")
        sched.set_timesteps(steps)
        a = diff.alphas_cumprod[int(sched.timesteps[0])]
        exact = sigma * z / (a * sigma ** 2 + 1 - a).sqrt()
        x = diff.sample(_gaussian_v(diff, sigma), shape, torch.Generator().manual_seed(0), steps=steps,
                        solver=solver, spacing="trailing")
        return float((x - exact).abs().mean() / exact.abs().mean())

    assert err(50, "ddim") < 0.06 and err(50, "dpmpp") < 0.01  # both converge; the second-order one faster
    assert err(10, "dpmpp") < 0.75 * err(10, "ddim")
    with pytest.raises(ValueError, match="unknown solver"):
        diff.sample(_gaussian_v(diff, sigma), shape, steps=4, solver="euler")
    with pytest.raises(ValueError, match="trailing"):
        diff.sample(_gaussian_v(diff, sigma), shape, steps=4, solver="dpmpp", spacing="leading")
    with pytest.raises(ValueError, match="divides"):
        diff.sample(_gaussian_v(diff, sigma), shape, steps=8, solver="ddim", spacing="trailing")
    with pytest.raises(ValueError, match="fewer steps"):
        diff.sample(_gaussian_v(diff, sigma), shape, steps=100, solver="dpmpp", spacing="trailing")


def test_factorised_conv_starts_as_a_per_frame_conv_and_learns_to_mix_time():
    from ise.models.unet import ResBlock, SpaceTimeConv

    torch.manual_seed(0)
    conv = SpaceTimeConv(4, 6)
    x = torch.randn(2, 4, 5, 8, 8)
    # the temporal factor starts as the identity: the layer is the spatial conv alone, frame by frame
    torch.testing.assert_close(conv(x), conv.spatial(x))
    y = conv(x)
    x2 = x.clone()
    x2[:, :, 0] += 1.0
    assert torch.equal(conv(x2)[:, :, 1:], y[:, :, 1:])  # no mixing over time yet
    # one gradient step on a target that needs frame 0 at frame 1 gives the temporal factor a tap there
    target = torch.roll(conv.spatial(x).detach(), 1, dims=2)
    loss = ((conv(x) - target) ** 2).mean()
    loss.backward()
    assert float(conv.temporal.weight.grad[:, :, 0].abs().sum()) > 0
    with torch.no_grad():
        conv.temporal.weight -= 0.5 * conv.temporal.weight.grad
    assert not torch.equal(conv(x2)[:, :, 1], conv(x)[:, :, 1])  # frame 1 now sees frame 0
    # a residual branch's last conv starts at zero and still gets gradients on its spatial factor
    blk = ResBlock(4, 4, 8, 0.0, conv="2+1d")
    emb = torch.randn(2, 8)
    assert torch.equal(blk(x, emb), x)
    blk(x, emb).square().sum().backward()
    assert float(blk.conv2.spatial.weight.grad.abs().sum()) > 0


def test_factorised_network_has_fewer_weights_and_the_same_contract():
    cfg3 = TINY
    cfg21 = UNetConfig(**{**TINY.__dict__, "conv": "2+1d"})
    torch.manual_seed(0)
    n3, n21 = (_randomised(VideoUNet(c)) for c in (cfg3, cfg21))
    x, first, task, state = _batch()
    t = torch.tensor([3, 60])
    out = n21(x, first, t, task, state, None, torch.tensor([MODE_PLAN, MODE_IDENTIFY]))
    assert out.shape == x.shape and torch.isfinite(out).all()
    assert sum(p.numel() for p in n21.parameters()) < sum(p.numel() for p in n3.parameters())
    with pytest.raises(ValueError, match="unknown conv"):
        VideoUNet(UNetConfig(**{**TINY.__dict__, "conv": "2d"}))


def test_batch_one_convolutions_are_conv3d_computed_in_2d():
    from ise.models.conv import Conv3dAs2d, TemporalConv

    torch.manual_seed(0)
    for kernel, stride, padding in [(3, 1, 1), ((1, 3, 3), (1, 2, 2), (0, 1, 1)), ((1, 3, 3), 1, (0, 1, 1))]:
        conv = Conv3dAs2d(5, 3, kernel, stride=stride, padding=padding)
        ref = torch.nn.Conv3d(5, 3, kernel, stride=stride, padding=padding)
        ref.load_state_dict(conv.state_dict())  # the same parameters and keys as a Conv3d
        x = torch.randn(1, 5, 6, 9, 7, requires_grad=True)
        y = conv(x)
        torch.testing.assert_close(y, ref(x), atol=1e-5, rtol=1e-5)
        y.square().sum().backward()
        g = x.grad.clone()
        x.grad = None
        ref(x).square().sum().backward()
        torch.testing.assert_close(g, x.grad, atol=1e-4, rtol=1e-4)
        xb = torch.randn(2, 5, 6, 9, 7)
        assert torch.equal(conv(xb), ref(xb))  # batches go to Conv3d itself
    tconv = TemporalConv(5, 4, (3, 1, 1), padding=(1, 0, 0))
    ref = torch.nn.Conv3d(5, 4, (3, 1, 1), padding=(1, 0, 0))
    ref.load_state_dict(tconv.state_dict())
    x = torch.randn(2, 5, 6, 9, 7)
    torch.testing.assert_close(tconv(x), ref(x), atol=1e-5, rtol=1e-5)
