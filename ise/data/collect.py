"""Scripted data collection: per object several wrong-guess attempts, then the correct one (design §3).

An *object* is one (layout, θ) pair: a layout is a scene seed (where the bar, brick, box or faucet
stands), θ a value of the task's training grid. Its attempts all share the object ID: ``n_failures``
guesses that are correct for *other* planned θ values (distinct, in random order), then the correct
guess. Whether an attempt succeeded is what the physics said (``success``), not an assumption.

Two designs (``collect.design``):

- ``crossed`` (the paper's, the default): every layout is collected with every planned θ. The
  reference code keys its data ``{seed}_{true θ}_{guess}`` over 10 training seeds, so its 250 push-bar
  objects are 10 layouts × the 25-value grid, each failing with the other 24 values. A training first
  frame then appears with every θ, and only the state embedding tells those success videos apart.
- ``per_object``: every object has a layout of its own (θ balanced over the grid), so the first frame
  alone identifies a training object; kept to measure what crossing changes.

Splits are by layout (``split_layouts``): val/test objects are scenes the model never saw, as at
evaluation time (new seeds). Under ``per_object`` that is the same as splitting by object.

Determinism: the plan is a pure function of the params, and every episode is simulated from its own
(seed, θ, guess); shards are units of work, so the same params give the same index and frames for any
number of workers.
"""

from __future__ import annotations

import dataclasses
import logging
import multiprocessing as mp
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
from tqdm.auto import tqdm

from ise.constants import ALL_TASKS
from ise.data.shards import ShardError, episode_key, read_shard_meta, write_shard
from ise.envs import make_env, oracle_guess, rollout
from ise.envs.spec import get_spec

log = logging.getLogger(__name__)

Design = Literal["crossed", "per_object"]


@dataclasses.dataclass(frozen=True)
class TaskPlan:
    """How much of one task to collect: ``layouts`` × ``thetas`` objects, ``failures`` wrong guesses each.

    ``thetas``: planned θ values per layout, spread evenly over the training grid (``planned_thetas``);
    ``None`` = the whole grid.
    """

    layouts: int
    thetas: int | None
    failures: int

    def n_thetas(self, task: str) -> int:
        return len(planned_thetas(task, self.thetas))

    def n_objects(self, task: str) -> int:
        return self.layouts * self.n_thetas(task)


#: Per task: (layouts, θ values per layout, failures per object).
#: ``paper``: design §3 "Number of demonstrations" (failed/successful 6000/250, 6000/250, 1560/130,
#: 20/20, 20/20) = 10 layouts × the whole θ grid, each object failing with every other planned value.
#: Our brick grid has 17 frictions, the paper's 13: the preset plans 13 of ours, spread evenly
#: (``planned_thetas``: 0.24 0.25 0.27 0.28 0.29 0.31 0.32 0.33 0.35 0.36 0.37 0.39 0.40).
#: ``paper28``: its 28 % variant (1000/250, 1000/250, 1300/130, 20/20, 20/20).
#: ``default``: sized for a 2-core CPU (≤ 10 minutes): 12 layouts × the whole grid with 3 failures for
#: the continuous tasks, 40 layouts × both modes for the discrete ones.
PRESETS: dict[str, dict[str, TaskPlan]] = {
    "default": {"push_bar": TaskPlan(12, None, 3), "pick_bar": TaskPlan(12, None, 3),
                "slide_brick": TaskPlan(12, None, 3), "open_box": TaskPlan(40, None, 1),
                "turn_faucet": TaskPlan(40, None, 1)},
    "paper": {"push_bar": TaskPlan(10, None, 24), "pick_bar": TaskPlan(10, None, 24),
              "slide_brick": TaskPlan(10, 13, 12), "open_box": TaskPlan(10, None, 1),
              "turn_faucet": TaskPlan(10, None, 1)},
    "paper28": {"push_bar": TaskPlan(10, None, 4), "pick_bar": TaskPlan(10, None, 4),
                "slide_brick": TaskPlan(10, 13, 10), "open_box": TaskPlan(10, None, 1),
                "turn_faucet": TaskPlan(10, None, 1)},
}
SEED_STRIDE = 10_000  # collection seeds: task index (ALL_TASKS) · 10 000 + layout (evaluation uses ≥ 100 000)


def planned_thetas(task: str, n: int | None) -> tuple:
    """The ``n`` θ values collected per layout: the whole training grid (``None``), or ``n`` of its
    values at evenly spaced indices, both ends included (for 13 of 17 frictions: the paper's count)."""
    grid = tuple(get_spec(task).train_grid)
    if n is None or n >= len(grid):
        return grid
    if n < 1:
        raise ValueError(f"{task}: at least one θ value per layout is needed, got {n}")
    idx = np.unique(np.round(np.linspace(0, len(grid) - 1, n)).astype(int)) if n > 1 else np.array([len(grid) // 2])
    return tuple(grid[int(i)] for i in idx)


@dataclasses.dataclass(frozen=True)
class Episode:
    task: str
    object_id: int
    attempt: int
    seed: int
    hidden: float | str
    guess: float | str
    correct: bool
    layout: int = 0

    @property
    def key(self) -> str:
        return episode_key(self.task, self.object_id, self.attempt)


def plan_task(task: str, plan: TaskPlan, design: Design = "crossed") -> list[list[Episode]]:
    """Episodes of every object of ``task``: ``plan.failures`` wrong guesses, then the correct one.

    ``crossed``: object ``layout · n_θ + j`` is layout ``layout`` (seed ``task · 10 000 + layout``) with
    the j-th planned θ. ``per_object``: the same number of objects, each on a layout of its own, θ
    balanced over the planned values in a seeded order.
    """
    thetas = list(planned_thetas(task, plan.thetas))
    if plan.failures > len(thetas) - 1:
        raise ValueError(f"{task}: {plan.failures} distinct wrong guesses asked, but only {len(thetas) - 1} "
                         "other θ values are planned per layout")
    t_idx = ALL_TASKS.index(task)
    rng = np.random.default_rng([t_idx, 0xC011EC7])
    n_obj = plan.layouts * len(thetas)
    if design == "crossed":
        assign = [(obj // len(thetas), obj % len(thetas)) for obj in range(n_obj)]
    elif design == "per_object":
        order = np.resize(np.arange(len(thetas)), n_obj)
        rng.shuffle(order)
        assign = [(obj, int(j)) for obj, j in enumerate(order)]
    else:
        raise ValueError(f"unknown collection design {design!r}: expected 'crossed' or 'per_object'")
    objects = []
    for obj, (layout, j) in enumerate(assign):
        theta = thetas[j]
        others = [g for i, g in enumerate(thetas) if i != j]
        wrong = [others[int(i)] for i in rng.choice(len(others), size=plan.failures, replace=False)]
        guesses = [oracle_guess(task, w) for w in wrong] + [oracle_guess(task, theta)]
        seed = t_idx * SEED_STRIDE + layout
        objects.append([Episode(task, obj, a, seed, theta, g, a == plan.failures, layout)
                        for a, g in enumerate(guesses)])
    return objects


def split_layouts(task: str, n_layouts: int, val: float, test: float, seed: int = 0) -> list[str]:
    """Split label per layout ('train' / 'val' / 'test'), a seeded permutation of the layouts.

    At least one layout goes to each held-out split that has a non-zero fraction (given ≥ 3 layouts).
    """
    rng = np.random.default_rng([ALL_TASKS.index(task), seed, 0x5B11])
    n_val, n_test = int(round(val * n_layouts)), int(round(test * n_layouts))
    if n_layouts >= 3:
        n_val, n_test = max(n_val, 1 if val > 0 else 0), max(n_test, 1 if test > 0 else 0)
    labels = ["train"] * n_layouts
    perm = rng.permutation(n_layouts)
    for i in perm[:n_val]:
        labels[i] = "val"
    for i in perm[n_val : n_val + n_test]:
        labels[i] = "test"
    return labels


@dataclasses.dataclass(frozen=True)
class ShardJob:
    path: Path
    rel: str
    episodes: tuple[Episode, ...]
    n_frames: int
    image_size: int


_ENVS: dict = {}


def _meta(ep: Episode, success: bool, length: int, steps, n_frames: int, size: int) -> dict:
    return {"task": ep.task, "object_id": ep.object_id, "attempt": ep.attempt, "seed": ep.seed, "layout": ep.layout,
            "hidden": ep.hidden, "guess": ep.guess, "correct": ep.correct, "success": bool(success),
            "length": int(length), "frame_steps": [int(s) for s in steps], "n_frames": n_frames,
            "image_size": size}


def _run_shard(job: ShardJob) -> int:
    env = _ENVS.get((job.episodes[0].task, job.image_size))
    if env is None:
        env = _ENVS[(job.episodes[0].task, job.image_size)] = make_env(job.episodes[0].task, image_size=job.image_size)
    samples = []
    for ep in job.episodes:
        env.reset(seed=ep.seed, options={"hidden": ep.hidden})
        r = rollout(env, ep.guess, n_frames=job.n_frames)
        samples.append((ep.key, r.frames, _meta(ep, r.success, r.length, r.frame_steps, job.n_frames, job.image_size)))
    write_shard(job.path, samples)
    return len(samples)


def _shard_matches(job: ShardJob) -> bool:
    """An existing shard is reused only if it holds exactly the planned episodes at these settings."""
    try:
        metas = read_shard_meta(job.path)
    except ShardError as err:
        log.warning("%s; collecting it again", err)
        return False
    want = [(e.key, e.seed, e.hidden, e.guess) for e in job.episodes]
    have = [(m["key"], m["seed"], m["hidden"], m["guess"]) for m in metas]
    same_settings = all(m["n_frames"] == job.n_frames and m["image_size"] == job.image_size for m in metas)
    return want == have and same_settings


def collect(
    root: Path,
    tasks: Sequence[str],
    plans: dict[str, TaskPlan],
    *,
    n_frames: int,
    image_size: int,
    objects_per_shard: int,
    val_fraction: float,
    test_fraction: float,
    design: Design = "crossed",
    split_seed: int = 0,
    workers: int = 1,
    progress: bool = True,
) -> tuple[list[dict], dict]:
    """Collect every planned episode into ``root/<task>/*.tar`` and return (index rows, stats).

    Complete shards that match the plan are kept (an interrupted run resumes); shards outside the
    plan and stale temporary files are removed. Shards are rendered in ``workers`` spawned processes.
    """
    root = Path(root)
    jobs, labels = [], {}
    for task in tasks:
        objects = plan_task(task, plans[task], design)
        n_layouts = 1 + max(obj[0].layout for obj in objects)
        labels[task] = split_layouts(task, n_layouts, val_fraction, test_fraction, split_seed)
        planned = set()
        for s in range(0, len(objects), objects_per_shard):
            rel = f"{task}/{task}-{s // objects_per_shard:05d}.tar"
            planned.add(rel)
            eps = tuple(e for obj in objects[s : s + objects_per_shard] for e in obj)
            jobs.append(ShardJob(root / rel, rel, eps, n_frames, image_size))
        task_dir = root / task
        if task_dir.exists():
            for f in task_dir.iterdir():
                if f"{task}/{f.name}" not in planned:
                    log.info("removing %s (not in the plan)", f)
                    f.unlink()
    todo = [j for j in jobs if not (j.path.exists() and _shard_matches(j))]
    n_todo = sum(len(j.episodes) for j in todo)
    log.info("%d shards planned, %d to collect (%d episodes)", len(jobs), len(todo), n_todo)
    t0 = time.perf_counter()
    bar = tqdm(total=n_todo, desc="collect", unit="ep", disable=not progress)
    try:
        if workers <= 1 or len(todo) <= 1:
            for job in todo:
                bar.update(_run_shard(job))
        else:
            with mp.get_context("spawn").Pool(workers) as pool:
                for n in pool.imap_unordered(_run_shard, todo):
                    bar.update(n)
    finally:
        bar.close()
    seconds = time.perf_counter() - t0
    rows, nbytes = [], 0
    for job in jobs:
        nbytes += job.path.stat().st_size
        layout_of = {e.key: e.layout for e in job.episodes}
        for m in read_shard_meta(job.path):
            layout = layout_of[m["key"]]
            rows.append({**{k: m[k] for k in ("task", "object_id", "attempt", "hidden", "guess", "success",
                                              "length", "seed", "correct", "n_frames", "key")},
                         "layout": layout, "split": labels[m["task"]][layout], "shard": job.rel})
    n_eps = sum(len(j.episodes) for j in jobs)
    stats = {"episodes": n_eps, "episodes_collected": n_todo, "collect_seconds": round(seconds, 2),
             "episodes_per_s": round(n_todo / seconds, 3) if n_todo and seconds > 0 else None,
             "bytes_total": nbytes, "bytes_per_episode": round(nbytes / max(n_eps, 1), 1), "shards": len(jobs)}
    return rows, stats
