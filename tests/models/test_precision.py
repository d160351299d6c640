"""bf16-weight copies of the networks (what the planner samples and refines with under bf16 autocast)
give the outputs and input gradients of the fp32 networks that autocast casts at every call."""

import numpy as np
import torch

from ise.models import MODE_IDENTIFY
from ise.models.module import VideoDiffusionModule
from ise.models.precision import bf16_weights, native_bf16, resolve_precision
from ise.models.upsampler import Upsampler
from ise.planning.planner import autocast


def _module():
    torch.manual_seed(0)
    unet = {"base_channels": 8, "channel_mult": (1, 2), "num_res_blocks": 1, "attention_levels": (1,),
            "state_dim": 4, "cond_dim": 16, "n_tasks": 5}
    m = VideoDiffusionModule(unet, sampling_steps=3, data={"state": "pca", "encoder": "pixels", "resolution": 16})
    for p in m.ema.parameters():
        if p.ndim > 1:
            torch.nn.init.normal_(p, std=0.05)
    return m.eval()


def test_bf16_weights_change_no_output_and_no_gradient():
    m = _module()
    net = m.ema
    fast = bf16_weights(net)
    linear = [mod for mod in fast.modules() if isinstance(mod, (torch.nn.Linear, torch.nn.Conv3d))]
    assert linear and all(mod.weight.dtype == torch.bfloat16 for mod in linear)
    assert all(p.dtype == torch.float32 for p in net.parameters())  # the original is untouched
    g = torch.Generator().manual_seed(0)
    x, first = torch.randn(2, 7, 3, 16, 16, generator=g), torch.rand(2, 3, 16, 16, generator=g) * 2 - 1
    t, task = torch.tensor([3, 70]), torch.tensor([0, 2])
    mode, mask = torch.full((2,), MODE_IDENTIFY), torch.ones(2, dtype=torch.bool)
    outs, grads = [], []
    for model in (net, fast):
        e = torch.randn(2, 4, generator=torch.Generator().manual_seed(1)).requires_grad_(True)
        with autocast(True):
            v = model(x, first, t, task, e, mask, mode)
            grads.append(torch.autograd.grad(v.float().pow(2).mean(), e)[0])
        outs.append(v.detach())
    assert outs[0].dtype == torch.bfloat16 and torch.equal(outs[0], outs[1])
    assert grads[0].abs().sum() > 0 and torch.equal(grads[0], grads[1])
    # sampling through the module with the copy: the same plans
    st = torch.randn(2, 4, generator=torch.Generator().manual_seed(2))
    with autocast(True):
        a = m.sample(first, task, st, mask, generator=torch.Generator().manual_seed(3))
        b = m.sample(first, task, st, mask, generator=torch.Generator().manual_seed(3), net=fast)
    assert torch.equal(a, b)


def test_bf16_upsampler_copy_upsamples_alike():
    torch.manual_seed(0)
    up = Upsampler(8).eval()
    torch.nn.init.normal_(up.out.weight, std=0.05)  # (zero-initialised: the output would be the input)
    low = torch.rand(1, 8, 3, 16, 16) * 2 - 1
    with torch.no_grad(), autocast(True):
        a, b = up(low), bf16_weights(up)(low)
    assert torch.equal(a, b) and np.isfinite(a.float().numpy()).all()


def test_bf16_is_native_on_amx_and_avx512_bf16_unless_the_environment_caps_torch_below_it(monkeypatch):
    amx = "flags : fpu avx2 fma avx512f avx512_bf16 amx_bf16 amx_tile"
    zen4 = "flags : fpu avx2 fma avx512f avx512_bf16 avx512_vnni"
    avx2 = "flags : fpu avx2 fma f16c"
    assert native_bf16(amx, {}) and native_bf16(zen4, {})
    assert not native_bf16(avx2, {}) and not native_bf16("flags : avx512f avx512_vnni", {})  # no bf16 instructions
    emulated = {"ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2"}  # issue 27's AVX2 profile
    assert not native_bf16(amx, emulated) and not native_bf16(zen4, emulated)
    assert not native_bf16(zen4, {"ONEDNN_MAX_CPU_ISA": "AVX512_CORE"})  # oneDNN's convolutions without bf16
    assert not native_bf16(zen4, {"ATEN_CPU_CAPABILITY": "default"})
    assert native_bf16(amx, {"ONEDNN_MAX_CPU_ISA": "AVX512_CORE_BF16", "ATEN_CPU_CAPABILITY": "avx512"})
    assert native_bf16(amx, {"ONEDNN_MAX_CPU_ISA": "ALL"})
    # precision: auto follows it on a CPU, whatever this host has; an explicit precision is kept
    import ise.models.precision as precision

    for native, expected in ((True, "bf16-mixed"), (False, "32-true")):
        monkeypatch.setattr(precision, "native_bf16", lambda native=native: native)
        assert resolve_precision("auto", "cpu") == expected
        assert resolve_precision("32-true", "cpu") == "32-true"
