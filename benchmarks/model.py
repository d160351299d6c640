"""Benchmark the video model on this CPU profile: parameters, train-step seconds, sampling of n = 2 plans
(the evaluation's DPM-Solver++ 4 steps, the previous default's 6, the paper's 25-step DDIM),
super-resolution of 2 plans.

Usage: python benchmarks/model.py [--out reports/bench/model.json] [--presets default paper] [--repeats 3]

Synthetic batches of each preset's training shape (its batch of 8 × 32² clips, 32-d PCA state, the
guide input as the default trains with). Each result is recorded under the CPU profile
(``benchmarks/cpu.py``: ``amx``, ``avx512``, ``avx2``, or ``avx2-emulated`` on a capped AMX machine)
and merged into the JSON as ``{profile: {"cpu": ..., preset: {...}}}``. bf16 autocast runs only where
the CPU has native bf16 (AMX or AVX512-BF16; elsewhere it is emulated, many times slower, and the
stages do not use it); fp32 always. ``--old`` also times the previous default (3×3×3 convolutions, base
32, batch 16), so the ratio new/old is measured in one run. The paper preset's step is timed only with
``--paper-step`` (minutes per step on a CPU). The machine is shared and noisy: compare only ratios
measured in one run.
"""

from __future__ import annotations

import argparse
import datetime
import json
import statistics
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.cpu import cpu_profile  # noqa: E402
from ise.models import MODE_PLAN  # noqa: E402
from ise.models.diffusion import VideoDiffusion  # noqa: E402
from ise.models.precision import native_bf16  # noqa: E402
from ise.models.presets import PRESETS  # noqa: E402
from ise.models.unet import UNetConfig, VideoUNet  # noqa: E402
from ise.models.upsampler import Upsampler  # noqa: E402
from ise.params import EvaluateParams  # noqa: E402

STATE_DIM = 32  # the default conditioning: the PCA-32 embedding (train.state: pca)
OLD_DEFAULT = {**PRESETS["default"], "conv": "3d", "base_channels": 32, "batch_size": 16, "max_steps": 1500}
"""The default before factorised convolutions (its step is what the AVX2 pipeline could not afford)."""


def _cfg(p: dict) -> UNetConfig:
    return UNetConfig(p["base_channels"], tuple(p["channel_mult"]), p["num_res_blocks"], tuple(p["attention_levels"]),
                      state_dim=STATE_DIM, conv=p["conv"], guide=True)  # as train.guide (its basis: zeros here)


def _median(fn, repeats: int) -> float:
    fn()  # warm-up
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def bench_preset(p: dict, repeats: int, precisions: list[str], step: bool = True) -> dict:
    torch.manual_seed(0)
    cfg = _cfg(p)
    net, diff = VideoUNet(cfg), VideoDiffusion(100, 25)
    opt = torch.optim.Adam(net.parameters(), 1e-4)
    b = p["batch_size"]
    x0, first = torch.randn(b, 7, 3, 32, 32), torch.randn(b, 3, 32, 32)
    task, state = torch.randint(0, 5, (b,)), torch.randn(b, cfg.state_dim)
    mode = torch.full((b,), MODE_PLAN)
    res = {"n_params": sum(x.numel() for x in net.parameters()), "batch": b, "max_steps": p["max_steps"],
           "conv": p["conv"], "base_channels": p["base_channels"]}

    def train_step(bf16: bool):
        def run():
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                loss = diff.loss(lambda x, t: net(x, first, t, task, state, None, mode), x0).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        return run

    def sample(bf16: bool, steps: int, solver: str, spacing: str):
        f2, t2, s2, m2 = first[:2], task[:2], state[:2], mode[:2]
        ones = torch.ones(2, dtype=torch.bool)

        def pair(x, t):  # conditioned and null in one call, as the planner guides
            v = net(torch.cat([x, x]), torch.cat([f2, f2]), torch.cat([t, t]), torch.cat([t2, t2]),
                    torch.cat([s2, s2]), torch.cat([ones, ~ones]), torch.cat([m2, m2]))
            return v[:2], v[2:]

        def run():
            with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                diff.sample(lambda x, t: net(x, f2, t, t2, s2, None, m2), (2, 7, 3, 32, 32), guidance_scale=1.0,
                            pair_fn=pair, steps=steps, solver=solver, spacing=spacing)
        return run

    for name in precisions:
        bf16 = name == "bf16"
        if step:
            res[f"train_step_s_{name}"] = round(_median(train_step(bf16), repeats), 4)
            res[f"train_fit_min_{name}"] = round(res[f"train_step_s_{name}"] * p["max_steps"] / 60, 1)
        for steps in sorted({EvaluateParams().sampling_steps, 6}):  # the evaluation's default sampler and the previous 6
            res[f"plan2_dpmpp{steps}_guided_s_{name}"] = round(_median(sample(bf16, steps, "dpmpp", "trailing"), repeats), 4)
        res[f"plan2_ddim25_guided_s_{name}"] = round(_median(sample(bf16, 25, "ddim", "leading"), max(1, repeats // 2)), 4)
    return res


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "reports/bench/model.json")
    parser.add_argument("--presets", nargs="*", default=["default"], choices=sorted(PRESETS))
    parser.add_argument("--old", action="store_true", help="also time the previous default (3-D, base 32, batch 16)")
    parser.add_argument("--paper-step", action="store_true", help="also time the paper preset's training step")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    torch.set_flush_denormal(True)  # as the train stage (EMA of zero-initialised layers)
    cpu = cpu_profile()
    precisions = (["bf16"] if native_bf16() else []) + ["fp32"]  # as precision: auto decides
    t_start = time.perf_counter()
    rec = {"cpu": cpu, "threads": torch.get_num_threads(), "date": datetime.date.today().isoformat(),
           "precisions": precisions}
    runs = {name: PRESETS[name] for name in args.presets}
    if args.old:
        runs["old_default"] = OLD_DEFAULT
    for name, p in runs.items():
        step = name != "paper" or args.paper_step
        print(f"{name}: {p}", flush=True)
        rec[name] = bench_preset(p, args.repeats, precisions, step=step)
        for k, v in rec[name].items():
            print(f"  {k:32s} {v}", flush=True)
    if "old_default" in rec and "default" in rec:
        for name in precisions:
            k = f"train_step_s_{name}"
            rec[f"default_over_old_{k}"] = round(rec["default"][k] / rec["old_default"][k], 3)
            per_sample = (rec["default"][k] / rec["default"]["batch"]) / (rec["old_default"][k] / rec["old_default"]["batch"])
            rec[f"default_over_old_per_sample_{name}"] = round(per_sample, 3)
            k = f"plan2_dpmpp6_guided_s_{name}"
            rec[f"default_over_old_{k}"] = round(rec["default"][k] / rec["old_default"][k], 3)
    up = Upsampler(16).eval()  # train.sr_base_channels
    plans = torch.rand(2, 8, 3, 32, 32) * 2 - 1
    with torch.no_grad():
        rec["sr_2plans_s_fp32"] = round(_median(lambda: up(plans), args.repeats), 4)
    rec["n_params_upsampler"] = sum(x.numel() for x in up.parameters())
    rec["seconds"] = round(time.perf_counter() - t_start, 1)
    data = json.loads(args.out.read_text()) if args.out.exists() else {}
    data[cpu["profile"]] = rec
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"profile {cpu['profile']}, {rec['seconds']} s; wrote {args.out}")


if __name__ == "__main__":
    main()
