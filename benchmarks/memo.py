"""What the plan and execution memo (ise/planning/memo.py) saves the sweep points, measured in one run.

Usage: python benchmarks/memo.py [--params params.yaml] [--trials 4] [--tasks T ...]
           [--points ours_no_rejection n_candidates=1 reject_kernel=features reject_kernel=masked_l2 attract]
           [--out reports/bench/memo.json]

Runs the default point (`ours`, the evaluate section's setting) and then each of ``--points`` (a variant
name, or `field=value` of the evaluate section for `ours`) for ``--trials`` trials per task on Table 1's
seeds and θ, through the evaluation's own trial loop (`ise.eval.evaluate.evaluate_all`, the stage's
2 worker processes), twice: without a memo, and with one that the default point fills first, as the
evaluate stage fills it before the sweep stages. Every trial must come out the same both ways, attempt for
attempt (the run fails otherwise). Reported per point: wall seconds without and with the memo, their
ratio, the attempts whose plans and executions came from the memo; and the total over the points.
State, memo and MLflow store live in a temporary directory (nothing of the pipeline's is touched).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.cpu import cpu_profile  # noqa: E402

log = logging.getLogger("memo_bench")


def _point(p, spec: str):
    """The evaluate params of one benchmark point: a variant, or `field=value` for `ours`."""
    from ise.params import EvaluateParams

    if "=" not in spec:
        return p.model_copy(update={"variants": [spec]}), spec
    field, value = spec.split("=", 1)
    typed = type(getattr(p, field))(value) if not isinstance(getattr(p, field), str) else value
    return EvaluateParams.model_validate({**p.model_dump(), field: typed, "variants": ["ours"]}), "ours"


def _outcomes(state: Path, name: str, tasks: list[str]) -> dict:
    out = {}
    for task in tasks:
        (path,) = state.glob(f"*/{name}/{task}.jsonl")
        for line in path.read_text().splitlines():
            t = json.loads(line)
            out[(task, t["trial"])] = [{k: v for k, v in a.items() if k not in ("seconds", "memo", "memo_plans")} for a in t["attempts"]]
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--models", default="data/models")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--trials", type=int, default=4)
    parser.add_argument("--tasks", nargs="+", default=None)
    parser.add_argument("--points", nargs="+", default=["ours_no_rejection", "n_candidates=1", "reject_kernel=features",
                                                         "reject_kernel=masked_l2", "attract"])
    parser.add_argument("--out", default="reports/bench/memo.json")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    tmp = Path(tempfile.mkdtemp(prefix="memo_bench_"))
    os.environ["MLFLOW_TRACKING_URI"] = f"sqlite:///{tmp / 'mlflow.db'}"

    # after MUJOCO_GL and the MLflow store are set: importing the envs loads MuJoCo
    from ise.eval.cache import state_dir, video_setting, with_memo
    from ise.eval.evaluate import evaluate_all
    from ise.params import load_section

    p = load_section(args.params, "evaluate")
    action = load_section(args.params, "action")
    weights = load_section(args.params, "encode").weights
    tasks = args.tasks or list(p.tasks)
    p = p.model_copy(update={"tasks": tasks, "n_trials": args.trials, "n_trials_by_variant": {}, "gif_trials": 0,
                             "mlflow_experiment": "memo-bench"})
    paths = {"models": args.models, "embeddings": args.embeddings, "raw": args.raw, "weights": weights,
             "baselines": "data/baselines"}
    points = [("ours (default)", p.model_copy(update={"variants": ["ours"]}), "ours")]
    points += [(spec, *_point(p, spec)) for spec in args.points]
    results = {}
    for arm in ("without", "with"):
        for label, q, name in points:
            setting = video_setting(q, action, Path(args.models), weights)
            run_paths = with_memo({**paths, "memo": str(tmp / "memo")}, setting) if arm == "with" else paths
            state = state_dir(tmp / arm / label.replace("=", "_").replace(" ", "_"), setting)
            t0 = time.perf_counter()
            s = evaluate_all(q, action, run_paths, state, tmp / "reports" / arm / label.replace(" ", "_"))[name]
            seconds = time.perf_counter() - t0
            r = results.setdefault(label, {})
            r[f"seconds_{arm}"] = round(seconds, 1)
            r[f"memo_hits_{arm}"] = {k: sum(s[t]["memo_hits"][k] for t in tasks) for k in ("plan", "act", "candidates")}
            r["n_attempts"] = sum(s[t]["n_attempts"] for t in tasks)
            r.setdefault("outcomes", {})[arm] = _outcomes(state.parent, name, tasks)
            log.info("%s, %s the memo: %.1f s, memo hits %s of %d attempts", label, arm, seconds,
                     r[f"memo_hits_{arm}"], r["n_attempts"])
    for label, r in results.items():
        same = r.pop("outcomes")
        if same["with"] != same["without"]:
            raise SystemExit(f"{label}: the trials with the memo differ from those without it")
        r["same_trials"] = True
        r["ratio"] = round(r["seconds_with"] / r["seconds_without"], 3)
    sweep = [r for label, r in results.items() if label != "ours (default)"]
    total = {"seconds_without": round(sum(r["seconds_without"] for r in sweep), 1),
             "seconds_with": round(sum(r["seconds_with"] for r in sweep), 1)}
    total["ratio"] = round(total["seconds_with"] / total["seconds_without"], 3)
    out = {"points": results, "sweep_points_total": total, "trials_per_task": args.trials, "tasks": tasks,
           "cpu": cpu_profile(), "machine": platform.processor() or platform.machine(),
           "date": time.strftime("%Y-%m-%d"), "memo_bytes": sum(f.stat().st_size for f in (tmp / "memo").rglob("*.pkl"))}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    print(json.dumps(out, indent=1, sort_keys=True))


if __name__ == "__main__":
    main()
