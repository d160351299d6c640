"""DVC stage `triple_faucet_collect` (experiments/triple_faucet/dvc.yaml): the triple faucet's videos.

Usage: python stages/triple_faucet_collect.py --params params.yaml --out data/triple_faucet/raw \
           --report reports/triple_faucet/collect.json

`triple_faucet.layouts` layouts × the 8 modes of `turn_faucets`, every object tried with all 8 guesses,
collected as the collect stage collects a suite task (WebDataset shards and a Parquet index; frames and
image size from `collect.n_frames` and `envs.image_size`; finished shards kept, so a rerun resumes).
Every video is a training video: the queries are fresh scenes (`stages/triple_faucet.py`).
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
from ise.envs.spec import FAUCETS_MODES
from ise.params import load_section

TASK = "turn_faucets"

log = logging.getLogger("triple_faucet_collect")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--out", default="data/triple_faucet/raw")
    parser.add_argument("--report", default="reports/triple_faucet/collect.json")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    p = load_section(args.params, "triple_faucet")
    c = load_section(args.params, "collect")
    envs = load_section(args.params, "envs")
    plan = TaskPlan(p.layouts, None, len(FAUCETS_MODES) - 1)  # every mode per layout, each object all 8 guesses
    log.info("%d layouts x 8 modes, %d guesses per object; %d frames at %d px", p.layouts, plan.failures + 1,
             c.n_frames, envs.image_size)
    t0 = time.perf_counter()
    out = Path(args.out)
    rows, stats = collect(out, [TASK], {TASK: plan}, n_frames=c.n_frames, image_size=envs.image_size,
                          objects_per_shard=c.objects_per_shard, val_fraction=0.0, test_fraction=0.0,
                          workers=p.workers)
    write_index(out / "index.parquet", rows)
    correct = [r for r in rows if r["correct"]]
    wrong = [r for r in rows if not r["correct"]]
    report = {**stats, "wall_seconds": round(time.perf_counter() - t0, 2), "layouts": p.layouts,
              "objects": len({r["object_id"] for r in rows}),
              "correct_attempt_success": sum(r["success"] for r in correct) / max(1, len(correct)),
              "wrong_attempt_success": sum(r["success"] for r in wrong) / max(1, len(wrong))}
    Path(args.report).parent.mkdir(parents=True, exist_ok=True)
    Path(args.report).write_text(json.dumps(report, indent=1, sort_keys=True) + "\n")
    log.info("%d episodes (%d collected now in %.1f s); correct guesses succeeded %.3f, wrong ones %.3f -> %s",
             stats["episodes"], stats["episodes_collected"], stats["collect_seconds"],
             report["correct_attempt_success"], report["wrong_attempt_success"], out / "index.parquet")


if __name__ == "__main__":
    main()
