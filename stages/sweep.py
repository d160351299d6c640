"""DVC stages `sweep_<axis>@<value>`: one point of an ablation sweep (design §2; params `sweeps`).

Usage: python stages/sweep.py --params params.yaml --axis n_candidates --point 3 --models data/models \
           --embeddings data/embeddings --raw data/raw --baselines data/baselines --eval-state data/eval \
           --state data/sweeps/n_candidates/3 --out reports/sweeps/n_candidates/3

`sweeps.axes.<axis>` says what the axis varies: `key: variant` (the point is a method variant, run
with the `evaluate` section as it is) or `key: evaluate.<field>` (the point is that field's value, for
the axis' `variant`). Each point runs `sweeps.n_trials` trials per task on Table 1's seeds and θ
(`evaluate.seed_start + i`), through the evaluate stage's trial loop (`ise.eval.evaluate`), with its
finished trials kept in `--state/<setting hash>/` (persist: an interrupted point resumes). Trials the
evaluate stage already ran in the same setting (`--eval-state`: the default point, and the variants it
runs at a smaller T) are copied, not rerun.

Writes `<out>/summary.json` (axis, key, value, variant, whether it is the default point, per task
replans mean ± s.e., T, success rate, reused trials, stage seconds) and `<out>/<variant>/<task>.json`
(the evaluate stage's per-(variant, task) report); MLflow: a parent run per task in experiment
`sweeps.mlflow_experiment`, tagged `sweep` = axis and `point` = value, a child run per trial. A
`dinov2` distance point without DINOv2 weights runs nothing and says so in its summary ("weights not
present", with how to get them); it is never replaced by another distance.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import time
from pathlib import Path

from ise.eval.cache import policy_setting, setting_hash, state_dir, video_setting, with_memo
from ise.eval.evaluate import evaluate_all
from ise.eval.run import rejection_weights_problem
from ise.jsonl import read_jsonl
from ise.params import BASELINE_ALGOS, EvaluateParams, ParamsError, load_section
from ise.tracking import stop_on_sigterm

log = logging.getLogger("sweep")


def point_params(p: EvaluateParams, sweeps, axis_name: str, point: str) -> tuple[EvaluateParams, object, bool]:
    """The evaluate params of point ``point`` (as its DVC stage name spells it) of axis ``axis_name``,
    its value as params.yaml writes it, and whether it is the default point (the evaluate section's
    own setting with variant `ours`)."""
    if axis_name not in sweeps.axes:
        raise ParamsError(f"sweeps.axes has no axis {axis_name!r} (axes: {', '.join(sweeps.axes) or 'none'}): "
                          f"add it to params.yaml or remove the stage sweep_{axis_name} from dvc.yaml")
    axis = sweeps.axes[axis_name]
    values = {str(v): v for v in axis.values}
    if point not in values:
        raise ParamsError(f"{point!r} is not a point of sweeps.axes.{axis_name}.values {axis.values}")
    value = values[point]
    if axis.key == "variant":
        q, name, default = p, value, value == "ours"
    else:
        field = axis.key.split(".", 1)[1]
        q = EvaluateParams.model_validate({**p.model_dump(), field: value})
        name, default = axis.variant, axis.variant == "ours" and getattr(p, field) == value
    q = q.model_copy(update={"variants": [name], "tasks": sweeps.tasks or p.tasks, "n_trials": sweeps.n_trials,
                             "n_trials_by_variant": {}, "gif_trials": sweeps.gif_trials,
                             "mlflow_experiment": sweeps.mlflow_experiment})
    return q, value, default


def reuse_trials(src: Path, dst: Path, variant: str, tasks: list[str], n_trials: int) -> int:
    """Copy the finished trials < ``n_trials`` of ``variant`` from the evaluate stage's state ``src``
    (the same setting hash) into ``dst`` where ``dst`` lacks them; the number copied."""
    copied = 0
    for task in tasks:
        s = src / variant / f"{task}.jsonl"
        if not s.exists():
            continue
        d = dst / variant / f"{task}.jsonl"
        have = {t["trial"] for t in read_jsonl(d)}
        new = []
        for t in read_jsonl(s):  # a line cut by a kill is skipped
            if t["trial"] < n_trials and t["trial"] not in have:
                new.append(json.dumps(t, sort_keys=True))
                have.add(t["trial"])
        if new:
            d.parent.mkdir(parents=True, exist_ok=True)
            with d.open("a") as f:
                f.write("".join(x + "\n" for x in new))
            copied += len(new)
    return copied


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--axis", required=True)
    parser.add_argument("--point", required=True)
    parser.add_argument("--models", default="data/models")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--baselines", default="data/baselines")
    parser.add_argument("--eval-state", default="data/eval", help="the evaluate stage's finished trials (read only)")
    parser.add_argument("--state", required=True)
    parser.add_argument("--memo", default=None, help="plan and execution memo shared with the other points (ise.planning.memo)")
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()
    t0 = time.perf_counter()
    p = load_section(args.params, "evaluate")
    sweeps = load_section(args.params, "sweeps")
    action = load_section(args.params, "action")
    weights = load_section(args.params, "encode").weights
    q, value, default = point_params(p, sweeps, args.axis, args.point)
    (name,) = q.variants
    axis = sweeps.axes[args.axis]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {"axis": args.axis, "key": axis.key, "value": value, "variant": name, "default": default,
               "n_trials": q.n_trials, "tasks": list(q.tasks), "seed_start": q.seed_start}
    problem = rejection_weights_problem(q)
    if problem:
        log.warning("sweep %s point %s runs nothing: %s", args.axis, args.point, problem)
        summary.update(status="weights not present", detail=problem, results={})
        (out / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
        state = Path(args.state)  # the stage's output exists (DVC requires it), holding why it is empty
        state.mkdir(parents=True, exist_ok=True)
        (state / "status.json").write_text(json.dumps({"status": "weights not present"}) + "\n")
        return
    paths = {"models": args.models, "embeddings": args.embeddings, "raw": args.raw, "weights": weights,
             "baselines": args.baselines, "memo": args.memo}
    if name in BASELINE_ALGOS:
        setting = policy_setting(q, [name], Path(args.baselines))
    else:
        setting = video_setting(q, action, Path(args.models), weights)
    state = state_dir(Path(args.state), setting)
    reused = reuse_trials(Path(args.eval_state) / setting_hash(setting), state, name, list(q.tasks), q.n_trials)
    log.info("sweep %s = %s (%s%s): %d trials reused from %s", args.axis, value, name,
             ", the default point" if default else "", reused, args.eval_state)
    tags = {"sweep": args.axis, "point": str(value), "sweep_key": axis.key, "default_point": str(default).lower()}
    if name not in BASELINE_ALGOS:
        paths = with_memo(paths, setting)
    results = evaluate_all(q, action, paths, state, out, tags)[name]
    summary.update(status="ok", setting=setting_hash(setting), reused_trials=reused,
                   stage_seconds=round(time.perf_counter() - t0, 1),
                   results={t: {k: s[k] for k in ("replans_mean", "replans_sem", "success_rate", "n_trials", "replans")}
                            for t, s in results.items()})
    (out / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    log.info("wrote %s", out / "summary.json")


if __name__ == "__main__":
    main()
