"""Benchmark the plan sampler: fewer steps and DPM-Solver++ against the paper's 25-step DDIM.

Usage: python benchmarks/sampler.py --models data/models --raw data/raw --embeddings data/embeddings/pixels \
           --out reports/bench/sampler.json [--per-task 8] [--repeats 3]

On held-out (val + test) layouts, one success clip per object (``--per-task`` per task), each planned
from its real first frame with its own canonical embedding, classifier-free guidance at the model's
scale (on every step, or on the first k: ``guided<k>``), the same noise for every sampler. Per
sampler: PSNR of its plan against the reference sampler's (DDIM, 25 leading steps: what `evaluate`
used before), PSNR against the ground-truth clip, and wall
seconds of one replan's sampling (n = 2 candidates, one torch thread, as an `evaluate` worker),
median over repeats, with its ratio to the reference measured in the same run. Fidelity here is a
filter only: what a sampler does to executed success is measured by the `conditioning` stage.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from collections import Counter
from pathlib import Path

import torch
from tqdm import tqdm

from ise.constants import TASKS
from ise.data.datamodule import load_clips
from ise.models import MODE_PLAN
from ise.planning.planner import autocast, load_planner
from ise.stats import mean_sem
from ise.video import psnr

REFERENCE = {"solver": "ddim", "spacing": "leading", "steps": 25}
CANDIDATES = [REFERENCE] + [{"solver": "ddim", "spacing": "trailing", "steps": s} for s in (10, 20)] + [
    {"solver": "dpmpp", "spacing": "trailing", "steps": s} for s in (6, 8, 10, 12, 15)] + [
    {"solver": "dpmpp", "spacing": "trailing", "steps": s, "guidance_steps": s // 2} for s in (6, 8)]


def _name(s: dict) -> str:
    guided = f"_guided{s['guidance_steps']}" if s.get("guidance_steps") is not None else ""
    return f"{s['solver']}_{s['spacing']}_{s['steps']}{guided}"


def heldout_items(raw: Path, emb_dir: Path, tasks: list[str], resolution: int, state: str, per_task: int) -> list:
    clips, _ = load_clips(raw, emb_dir, ["val", "test"], tasks, resolution, state=state)
    seen, per, items = set(), Counter(), []
    for i in range(len(clips)):
        if not clips.success[i] or clips.state_idx[i] < 0:
            continue
        task = int(clips.task[i])
        key = (task, int(clips.object_id[i]))
        if key in seen or per[task] >= per_task:
            continue
        seen.add(key)
        per[task] += 1
        items.append(clips[i])
    return items


@torch.no_grad()
def plans(module, items: list, sampler: dict, bf16: bool, seed: int, batch: int = 16) -> torch.Tensor:
    out = []
    for s in range(0, len(items), batch):
        part = items[s : s + batch]
        first = torch.stack([it["video"][0] for it in part])
        task = torch.stack([it["task"] for it in part])
        state = torch.stack([it["state"] for it in part])
        with autocast(bf16):
            fut = module.sample(first, task, state, torch.ones(len(part), dtype=torch.bool), MODE_PLAN,
                                generator=torch.Generator().manual_seed(seed + s), **sampler)
        out.append(fut.float().clamp(-1, 1))
    return torch.cat(out)


@torch.no_grad()
def replan_seconds(module, item: dict, sampler: dict, bf16: bool, repeats: int, n: int = 2) -> float:
    first = item["video"][0][None].expand(n, -1, -1, -1).contiguous()
    task = item["task"][None].expand(n).contiguous()
    state = item["state"][None].expand(n, -1).contiguous()
    mask = torch.ones(n, dtype=torch.bool)

    def once():
        t0 = time.perf_counter()
        with autocast(bf16):
            module.sample(first, task, state, mask, MODE_PLAN, generator=torch.Generator().manual_seed(0), **sampler)
        return time.perf_counter() - t0

    once()  # warm-up
    return statistics.median(once() for _ in range(repeats))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", default="data/models")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--embeddings", default="data/embeddings/pixels")
    parser.add_argument("--out", default="reports/bench/sampler.json")
    parser.add_argument("--per-task", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2, help="torch threads for the fidelity plans")
    args = parser.parse_args(argv)
    torch.set_flush_denormal(True)  # as the evaluate workers: EMA weights hold denormals
    planner = load_planner(Path(args.models), upsample=False)
    module, bf16 = planner.module, planner.bf16
    tasks = [t for t in TASKS if (Path(args.embeddings) / f"{t}.npz").exists()]
    items = heldout_items(Path(args.raw), Path(args.embeddings), tasks, planner.resolution,
                          planner.state_kind, args.per_task)
    gt = torch.stack([it["video"][1:] for it in items])
    torch.set_num_threads(args.threads)
    results, ref = {}, None
    for s in tqdm(CANDIDATES, desc="samplers", unit="sampler"):
        x = plans(module, items, s, bf16, seed=0)
        is_ref = ref is None
        ref = x if is_ref else ref
        results[_name(s)] = {"sampler": s,
                             "psnr_vs_reference": None if is_ref else mean_sem(psnr((x + 1) / 2, (ref + 1) / 2).tolist()),
                             "psnr_vs_truth": mean_sem(psnr((x + 1) / 2, (gt + 1) / 2).tolist())}
    torch.set_num_threads(1)
    for s in CANDIDATES:
        results[_name(s)]["replan_seconds"] = round(replan_seconds(module, items[0], s, bf16, args.repeats), 4)
    base = results[_name(REFERENCE)]["replan_seconds"]
    for r in results.values():
        r["seconds_over_reference"] = round(r["replan_seconds"] / base, 3)
    out = {"n_clips": len(items), "tasks": tasks, "guidance_scale": module.hparams.guidance_scale, "bf16": bf16,
           "reference": _name(REFERENCE), "machine": platform.processor() or platform.machine(),
           "samplers": results}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(f"{'sampler':24s} {'PSNR vs ref':>14s} {'PSNR vs truth':>14s} {'s/replan':>9s} {'÷ref':>6s}")
    for name, r in results.items():
        to_ref = r["psnr_vs_reference"] or (float("inf"), 0.0)
        print(f"{name:24s} {to_ref[0]:8.2f}±{to_ref[1]:.2f} "
              f"{r['psnr_vs_truth'][0]:8.2f}±{r['psnr_vs_truth'][1]:.2f} {r['replan_seconds']:9.3f} "
              f"{r['seconds_over_reference']:6.3f}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
