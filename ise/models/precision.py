"""Which Lightning precision to train and sample in: bf16 where the hardware runs it fast (design §4); bf16-weight
copies of the networks for sampling and refinement under autocast."""

from __future__ import annotations

import copy
from pathlib import Path

import torch


def has_amx() -> bool:
    """True on CPUs with AMX-BF16 (bf16 autocast is then ~3× faster than fp32, design §4)."""
    try:
        return "amx_bf16" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


def resolve_precision(precision: str, accelerator: str) -> str:
    if precision != "auto":
        return precision
    if accelerator in ("gpu", "cuda") or (accelerator == "auto" and torch.cuda.is_available()):
        return "bf16-mixed"
    return "bf16-mixed" if has_amx() else "32-true"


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
