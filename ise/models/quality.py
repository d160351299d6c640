"""What a trained video model's plans look like and how close they are to the truth, on held-out objects.

``write_sample_gif``: ground truth | conditioned plan | null-embedding plan, side by side. ``plan_quality``:
the core premise (plans conditioned on the object's embedding beat the null embedding), PSNR / SSIM.
"""

from __future__ import annotations

from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import torch

from ise.constants import ALL_TASKS
from ise.data.datamodule import to_model, to_uint8
from ise.models import MODE_PLAN
from ise.stats import mean_sem
from ise.video import psnr, ssim


def write_sample_gif(module, items: list[dict], path: Path, seed: int = 0, **sampler) -> Path:
    """One row per clip: its ground truth, the plan with its state embedding and with the null embedding (same
    noise). ``sampler``: ``steps``, ``solver``, ``spacing`` of the module's ``sample``."""
    video = torch.stack([it["video"] for it in items])
    first = video[:, 0]
    task = torch.stack([it["task"] for it in items])
    state = torch.stack([it["state"] for it in items])
    ones = torch.ones(len(items), dtype=torch.bool)
    g = torch.Generator().manual_seed(seed)
    cond = module.sample(first, task, state, ones, MODE_PLAN, generator=g, **sampler)
    g = torch.Generator().manual_seed(seed)
    null = module.sample(first, task, None, None, MODE_PLAN, generator=g, **sampler)
    rows = []
    for parts in zip(video, torch.cat([first[:, None], cond], 1), torch.cat([first[:, None], null], 1)):
        rows.append(np.concatenate([to_uint8(p) for p in parts], axis=2))  # (T, H, 3W, 3)
    grid = np.concatenate(rows, axis=1)
    grid = grid.repeat(2, axis=1).repeat(2, axis=2)
    path.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(path, list(grid), duration=0.25, loop=0)
    return path


@torch.no_grad()
def plan_quality(module, upsampler, clips, full: np.ndarray | None, batch: int = 16, seed: int = 0,
                 **sampler) -> dict:
    """The core premise: plans conditioned on the object's canonical embedding vs the null embedding,
    against the object's ground-truth success video from the same start (held-out objects).

    One sample per object and condition, the same noise for both conditions. PSNR/SSIM at the
    diffusion resolution (and PSNR at 128² after super-resolution when ``full`` is given). ``sampler``:
    ``steps``, ``solver``, ``spacing`` of the module's ``sample`` (default: its trained steps, DDIM).
    """
    idx = [i for i in range(len(clips)) if clips.success[i] and clips.state_idx[i] >= 0]
    seen, keep = set(), []
    for i in idx:  # one success video per object
        key = (int(clips.task[i]), int(clips.object_id[i]))
        if key not in seen:
            seen.add(key)
            keep.append(i)
    res = {"cond": [], "null": [], "cond_ssim": [], "null_ssim": [], "cond_128": [], "null_128": []}
    tasks = [int(clips.task[i]) for i in keep]
    module.eval()
    for s in range(0, len(keep), batch):
        items = [clips[i] for i in keep[s : s + batch]]
        video = torch.stack([it["video"] for it in items])
        first, gt = video[:, 0], video[:, 1:]
        task = torch.stack([it["task"] for it in items])
        state = torch.stack([it["state"] for it in items])
        ones = torch.ones(len(items), dtype=torch.bool)
        out = {}
        for name, st, mk in (("cond", state, ones), ("null", None, None)):
            g = torch.Generator().manual_seed(seed + s)
            out[name] = module.sample(first, task, st, mk, MODE_PLAN, generator=g, **sampler).clamp(-1, 1)
            res[name] += psnr((out[name] + 1) / 2, (gt + 1) / 2).tolist()
            res[f"{name}_ssim"] += ssim((out[name] + 1) / 2, (gt + 1) / 2).tolist()
            if full is not None and upsampler is not None and full.shape[-2] == 4 * first.shape[-1]:
                gt_full = to_model(full[keep[s : s + batch]])[:, 1:]
                up = upsampler(torch.cat([first[:, None], out[name]], 1))[:, 1:]
                res[f"{name}_128"] += psnr((up + 1) / 2, (gt_full + 1) / 2).tolist()
    summary = {"n_objects": len(keep)}
    for k, v in res.items():
        if v:
            m, e = mean_sem(v)
            summary[k] = {"mean": m, "sem": e}
    diff = np.array(res["cond"]) - np.array(res["null"])
    summary["cond_minus_null"] = dict(zip(("mean", "sem"), mean_sem(diff)))
    summary["per_task"] = {}
    for k in sorted(set(tasks)):
        sel = np.array(tasks) == k
        row = {"n_objects": int(sel.sum())}
        for name in ("cond", "null"):
            row[name] = float(np.mean(np.array(res[name])[sel]))
        row["cond_minus_null"], row["cond_minus_null_sem"] = mean_sem(diff[sel])
        summary["per_task"][ALL_TASKS[k]] = row
    return summary
