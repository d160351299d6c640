"""The CPU profile a benchmark ran on: the ISA flags that decide the video model's speed, and the caps set."""

from __future__ import annotations

import os
import platform
import time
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


def sgemm_gflops(n: int = 2048, threads: int = 2, repeats: int = 10) -> float:
    """The host's speed on a reference: GFLOP/s of an ``n``² fp32 matrix product on ``threads`` threads
    (machines of this project's kind range from ~30 to ~124 at the defaults). Recorded beside a
    benchmark's timings, so that figures from a slower host are read as such; the thread count is restored."""
    import torch  # heavy: only when measured

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        a, b = torch.randn(n, n), torch.randn(n, n)
        a @ b  # warm-up
        t0 = time.perf_counter()
        for _ in range(repeats):
            a @ b
        return round(2 * n**3 * repeats / (time.perf_counter() - t0) / 1e9, 1)
    finally:
        torch.set_num_threads(before)
