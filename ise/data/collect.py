"""Scripted data collection: per object several wrong-guess attempts, then the correct one (SPEC §3).

An *object* is one seed (scene layout) with θ from the task's training grid. Its attempts all share
the object ID: ``n_failures`` guesses that are correct for *other* grid values (distinct, in random
order; for the bars with 24 failures that is every other grid value, as in the paper's 6000/250),
then the correct guess. Whether an attempt succeeded is what the physics said (``success``), not an
assumption. Objects are split into train/val/test by object ID, never by episode.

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

import numpy as np
from tqdm.auto import tqdm

from ise.constants import TASKS
from ise.data.shards import ShardError, episode_key, read_shard_meta, write_shard
from ise.envs.spec import get_spec

log = logging.getLogger(__name__)

#: (objects, failures per object) per task. ``paper``: SPEC §3 "Number of demonstrations"
#: (failed/successful 6000/250, 6000/250, 1560/130, 20/20, 20/20); ``paper28``: its 28 % variant;
#: ``default``: sized to collect all five tasks in ≤ 15 minutes on a 2-core laptop CPU.
PRESETS: dict[str, dict[str, tuple[int, int]]] = {
    "default": {"push_bar": (100, 12), "pick_bar": (100, 12), "slide_brick": (80, 8),
                "open_box": (40, 1), "turn_faucet": (40, 1)},
    "paper": {"push_bar": (250, 24), "pick_bar": (250, 24), "slide_brick": (130, 12),
              "open_box": (20, 1), "turn_faucet": (20, 1)},
    "paper28": {"push_bar": (250, 4), "pick_bar": (250, 4), "slide_brick": (130, 10),
                "open_box": (20, 1), "turn_faucet": (20, 1)},
}
SEED_STRIDE = 10_000  # collection seeds: task index · 10 000 + object ID (evaluation uses ≥ 100 000)


@dataclasses.dataclass(frozen=True)
class Episode:
    task: str
    object_id: int
    attempt: int
    seed: int
    hidden: float | str
    guess: float | str
    correct: bool

    @property
    def key(self) -> str:
        return episode_key(self.task, self.object_id, self.attempt)


def plan_task(task: str, n_objects: int, n_failures: int) -> list[list[Episode]]:
    """Episodes of every object of ``task``: ``n_failures`` wrong guesses, then the correct one."""
    from ise.envs import oracle_guess

    spec = get_spec(task)
    grid = list(spec.train_grid)
    if n_failures > len(grid) - 1:
        raise ValueError(f"{task}: {n_failures} distinct wrong guesses asked, but the grid has only "
                         f"{len(grid) - 1} other values")
    t_idx = TASKS.index(task)
    rng = np.random.default_rng([t_idx, 0xC011EC7])
    thetas = np.resize(np.arange(len(grid)), n_objects)  # balanced over the grid
    rng.shuffle(thetas)
    objects = []
    for obj, j in enumerate(thetas):
        theta = grid[int(j)]
        others = [g for i, g in enumerate(grid) if i != j]
        wrong = [others[int(i)] for i in rng.choice(len(others), size=n_failures, replace=False)]
        guesses = [oracle_guess(task, w) for w in wrong] + [oracle_guess(task, theta)]
        seed = t_idx * SEED_STRIDE + obj
        objects.append([Episode(task, obj, a, seed, theta, g, a == n_failures) for a, g in enumerate(guesses)])
    return objects


def split_objects(task: str, n_objects: int, val: float, test: float, seed: int = 0) -> list[str]:
    """Split label per object ID ('train' / 'val' / 'test'), a seeded permutation of the IDs."""
    rng = np.random.default_rng([TASKS.index(task), seed, 0x5B11])
    n_val, n_test = int(round(val * n_objects)), int(round(test * n_objects))
    if n_objects >= 3:
        n_val, n_test = max(n_val, 1 if val > 0 else 0), max(n_test, 1 if test > 0 else 0)
    labels = ["train"] * n_objects
    perm = rng.permutation(n_objects)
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
    return {"task": ep.task, "object_id": ep.object_id, "attempt": ep.attempt, "seed": ep.seed,
            "hidden": ep.hidden, "guess": ep.guess, "correct": ep.correct, "success": bool(success),
            "length": int(length), "frame_steps": [int(s) for s in steps], "n_frames": n_frames,
            "image_size": size}


def _run_shard(job: ShardJob) -> int:
    from ise.envs import make_env, rollout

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
    counts: dict[str, tuple[int, int]],
    *,
    n_frames: int,
    image_size: int,
    objects_per_shard: int,
    val_fraction: float,
    test_fraction: float,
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
        n_obj, n_fail = counts[task]
        objects = plan_task(task, n_obj, n_fail)
        labels[task] = split_objects(task, n_obj, val_fraction, test_fraction, split_seed)
        planned = set()
        for s in range(0, n_obj, objects_per_shard):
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
        for m in read_shard_meta(job.path):
            rows.append({**{k: m[k] for k in ("task", "object_id", "attempt", "hidden", "guess", "success",
                                              "length", "seed", "correct", "n_frames", "key")},
                         "split": labels[m["task"]][m["object_id"]], "shard": job.rel})
    n_eps = sum(len(j.episodes) for j in jobs)
    stats = {"episodes": n_eps, "episodes_collected": n_todo, "collect_seconds": round(seconds, 2),
             "episodes_per_s": round(n_todo / seconds, 3) if n_todo and seconds > 0 else None,
             "bytes_total": nbytes, "bytes_per_episode": round(nbytes / max(n_eps, 1), 1), "shards": len(jobs)}
    return rows, stats
