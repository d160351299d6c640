"""DVC stage `door_collect` (experiments/door/dvc.yaml): the push-or-pull door's videos.

Usage: python stages/door_collect.py --params params.yaml --out data/door/raw --report reports/door/collect.json

`door.layouts + door.heldout_layouts` layouts of `open_door`, each holding both modes as objects, each
object tried with the other mode's guess (a failure) and its own (a success), collected as the collect
stage collects a suite task (WebDataset shards and a Parquet index; frames and image size from
`collect.n_frames` and `envs.image_size`; finished shards kept, so a rerun resumes). `door.heldout_layouts`
of them, drawn by the collection's seeded layout split, are split `test`: the training videos are the
other `door.layouts` × 4 (the paper's 20, 10 successes and 10 failures).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import time
from pathlib import Path

from ise.data.collect import TaskPlan, collect
from ise.data.index import write_index
from ise.params import load_section

TASK = "open_door"

log = logging.getLogger("door_collect")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--out", default="data/door/raw")
    parser.add_argument("--report", default="reports/door/collect.json")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    p = load_section(args.params, "door")
    c = load_section(args.params, "collect")
    envs = load_section(args.params, "envs")
    n_layouts = p.layouts + p.heldout_layouts
    log.info("%d layouts (%d held out) x 2 modes, 2 guesses per object; %d frames at %d px", n_layouts,
             p.heldout_layouts, c.n_frames, envs.image_size)
    t0 = time.perf_counter()
    out = Path(args.out)
    rows, stats = collect(out, [TASK], {TASK: TaskPlan(n_layouts, None, 1)}, n_frames=c.n_frames,
                          image_size=envs.image_size, objects_per_shard=c.objects_per_shard, val_fraction=0.0,
                          test_fraction=p.heldout_layouts / n_layouts, workers=p.workers)
    write_index(out / "index.parquet", rows)
    report = {**stats, "wall_seconds": round(time.perf_counter() - t0, 2)}
    for split in ("train", "test"):
        part = [r for r in rows if r["split"] == split]
        report[split] = {"videos": len(part), "successes": sum(r["success"] for r in part),
                         "layouts": len({r["layout"] for r in part}),
                         "correct_attempt_success": sum(r["success"] for r in part if r["correct"]) / max(1, sum(r["correct"] for r in part)),
                         "wrong_attempt_success": sum(r["success"] for r in part if not r["correct"]) / max(1, sum(not r["correct"] for r in part))}
    Path(args.report).parent.mkdir(parents=True, exist_ok=True)
    Path(args.report).write_text(json.dumps(report, indent=1, sort_keys=True) + "\n")
    log.info("%d episodes (%d collected now in %.1f s): train %s, test %s -> %s", stats["episodes"],
             stats["episodes_collected"], stats["collect_seconds"], report["train"], report["test"], out / "index.parquet")


if __name__ == "__main__":
    main()
