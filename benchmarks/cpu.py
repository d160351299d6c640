"""The CPU profile a benchmark ran on: the ISA flags that decide the video model's speed, and the caps set."""

from __future__ import annotations

import os
import platform
from pathlib import Path

FLAGS = ("avx2", "fma", "avx512f", "avx512_bf16", "avx512_vnni", "avx_vnni", "amx_bf16", "amx_tile")
CAPS = ("ATEN_CPU_CAPABILITY", "ONEDNN_MAX_CPU_ISA", "MKL_ENABLE_INSTRUCTIONS")


def cpu_profile() -> dict:
    """``{"profile", "model", "flags", "caps", "cores"}``: profile is ``amx``, ``avx512`` or ``avx2``
    (``<name>-emulated`` when an ISA cap below the CPU's best is set in the environment)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        text = ""
    words = set(text.split())
    model = next((line.split(":", 1)[1].strip() for line in text.splitlines() if line.startswith("model name")),
                 platform.processor())
    flags = [f for f in FLAGS if f in words]
    caps = {k: os.environ[k] for k in CAPS if k in os.environ}
    native = "amx" if "amx_bf16" in flags else "avx512" if "avx512f" in flags else "avx2"
    capped = {v.lower() for v in caps.values()}
    profile = native
    if native != "avx2" and capped & {"avx2", "avx2_vnni"}:
        profile = "avx2-emulated"
    elif native == "amx" and capped & {"avx512", "avx512_core", "avx512_core_bf16"}:
        profile = "avx512-emulated"
    return {"profile": profile, "model": model, "flags": flags, "caps": caps, "cores": os.cpu_count()}
