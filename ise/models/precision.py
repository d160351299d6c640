"""Which Lightning precision to train and sample in: bf16 where the hardware runs it fast (design §4); bf16-weight
copies of the networks for sampling and refinement under autocast."""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping
from pathlib import Path

import torch


BF16_FLAGS = ("amx_bf16", "avx512_bf16")
"""/proc/cpuinfo flags of native bf16 arithmetic: AMX-BF16, AVX512-BF16."""


def native_bf16(cpuinfo: str | None = None, env: Mapping[str, str] | None = None) -> bool:
    """True where the CPU runs bf16 natively (a flag of :data:`BF16_FLAGS`) and the environment does not
    cap torch below it: ``ATEN_CPU_CAPABILITY`` other than avx512, or ``ONEDNN_MAX_CPU_ISA`` without bf16 /
    AMX in its name (the AVX2 emulation of issue 27 sets both), where bf16 is emulated and several times
    slower than fp32. bf16 autocast is then ~3× faster than fp32 with AMX (design §4) and 1.5× a training
    step with AVX512-BF16 (docs/results.md, session 13). ``cpuinfo``, ``env``: for tests (default: this host's)."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            return False
    env = os.environ if env is None else env
    if not set(BF16_FLAGS) & set(cpuinfo.split()):
        return False
    aten = env.get("ATEN_CPU_CAPABILITY", "").lower()
    onednn = env.get("ONEDNN_MAX_CPU_ISA", "").lower()
    return aten in ("", "avx512") and (onednn in ("", "all") or "bf16" in onednn or "amx" in onednn)


def resolve_precision(precision: str, accelerator: str) -> str:
    """``precision: auto``: bf16 autocast on a GPU and on CPUs with native bf16 (:func:`native_bf16`), fp32
    elsewhere; any other value as given."""
    if precision != "auto":
        return precision
    if accelerator in ("gpu", "cuda") or (accelerator == "auto" and torch.cuda.is_available()):
        return "bf16-mixed"
    return "bf16-mixed" if native_bf16() else "32-true"


def bf16_weights(net: torch.nn.Module) -> torch.nn.Module:
    """A frozen copy of ``net`` whose Linear and Conv weights and biases are stored in bf16, to run under
    bf16 autocast (planning and refinement).

    Autocast casts an fp32 weight to bf16 at every call, and caches the cast only for weights that
    require grad; a frozen network's weights are therefore cast again in every forward pass. These are
    the same values autocast would produce (round to nearest), so the outputs and the gradients with
    respect to the inputs are identical (tested); only the casts are saved. Run it under autocast only:
    outside it the bf16 weights meet fp32 inputs and the call fails.
    """
    out = copy.deepcopy(net).requires_grad_(False)
    for mod in out.modules():
        if isinstance(mod, (torch.nn.Linear, torch.nn.Conv1d, torch.nn.Conv2d, torch.nn.Conv3d)):
            mod.weight.data = mod.weight.data.to(torch.bfloat16)
            if mod.bias is not None:
                mod.bias.data = mod.bias.data.to(torch.bfloat16)
    return out
