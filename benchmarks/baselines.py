"""Why the baselines stage trains two (algo, task) pairs side by side on one torch thread each.

Usage: python benchmarks/baselines.py [--params params.yaml] [--raw data/raw] [--embeddings data/embeddings]
           [--algo cql] [--task push_bar] [--steps 250] [--out reports/bench/baselines.json]

Times one real training of ``--algo`` on ``--task`` (`ise.baselines.train.train_all`, the baselines section's
settings but ``--steps`` gradient steps, no MLflow, into a temporary folder) three ways, each in a fresh
spawned process: alone on 2 torch threads, alone on 1, and two copies side by side on 1 thread each (the
stage's `baselines.workers: 2`). Prints and merges into ``--out`` under the CPU profile: the seconds of each,
and the throughput of the side-by-side pair relative to one 2-thread run after another
(``2 × t(2 threads) / wall(side by side)``: above 1, the workers pay).
"""

from __future__ import annotations

import argparse
import datetime
import json
import multiprocessing as mp
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.cpu import cpu_profile  # noqa: E402


def _train(job: tuple) -> float:
    """Seconds of one training (a spawned process's first and only job: its torch thread count is its own)."""
    threads, params, raw, emb, algo, task, steps = job
    import torch

    from ise.baselines.train import train_all
    from ise.params import load_section

    torch.set_num_threads(threads)
    p = load_section(params, "baselines").model_copy(update={"algos": [algo], "tasks": [task], "n_steps": steps,
                                                             "workers": 1})
    n_frames = load_section(params, "encode").n_frames
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        train_all(p, Path(raw), Path(emb), Path(out), n_frames, tracking=False)
    return round(time.perf_counter() - t0, 2)


def _in_processes(jobs: list[tuple]) -> tuple[list[float], float]:
    """Each job's seconds and the wall seconds, all jobs started together, one spawned process each."""
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(len(jobs), maxtasksperchild=1) as pool:
        seconds = pool.map(_train, jobs, chunksize=1)
    return seconds, round(time.perf_counter() - t0, 2)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--algo", default="cql", help="the stage's costliest: continuous CQL")
    parser.add_argument("--task", default="push_bar")
    parser.add_argument("--steps", type=int, default=250)
    parser.add_argument("--out", type=Path, default=ROOT / "reports/bench/baselines.json")
    args = parser.parse_args(argv)
    job = (args.params, args.raw, args.embeddings, args.algo, args.task, args.steps)
    (two,), _ = _in_processes([(2, *job)])
    (one,), _ = _in_processes([(1, *job)])
    pair, wall = _in_processes([(1, *job), (1, *job)])
    rec = {"cpu": cpu_profile(), "date": datetime.date.today().isoformat(), "algo": args.algo, "task": args.task,
           "steps": args.steps, "alone_2_threads_s": two, "alone_1_thread_s": one, "side_by_side_1_thread_s": pair,
           "side_by_side_wall_s": wall, "throughput_vs_2_threads_one_after_another": round(2 * two / wall, 2)}
    print(json.dumps(rec, indent=1))
    data = json.loads(args.out.read_text()) if args.out.exists() else {}
    data[rec["cpu"]["profile"]] = rec
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
