"""DVC stage `calibrate`: sweep the scripted policies' guesses on every task (design §3, §7).

Usage: python stages/calibrate.py --params params.yaml --out reports/calibration

Writes `<out>/summary.json` (per task: correct_guess_success, random_guess_success, n_seeds, tolerance,
plus the curve), one success-vs-guess-error plot per task, the slide-brick friction × height re-check,
and an MLflow run with the same numbers.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import time
from pathlib import Path

from ise.envs import brick_table, calibration
from ise.envs.spec import get_spec
from ise.params import ParamsError, load_section
from ise.plots import brick_grid, success_vs_error
from ise.tracking import log_metrics_flat, start_run, stop_on_sigterm

log = logging.getLogger("calibrate")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--out", default="reports/calibration")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering in this process and its workers
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()  # a kill ends this stage's MLflow runs KILLED, not RUNNING
    p = load_section(args.params, "calibrate")
    log.info("params: %s", p.model_dump())
    missing = [t for t in p.tasks if get_spec(t).continuous and t not in p.max_error]
    if missing:
        raise ParamsError(f"calibrate.max_error: no sweep half-width for {missing}; add e.g. `{missing[0]}: 0.05`")

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = list(range(p.seed_start, p.seed_start + p.n_seeds))
    summary, timings = {}, {}
    for task in p.tasks:
        t0 = time.perf_counter()
        spec = get_spec(task)
        errors = calibration.error_grid(p.max_error[task], p.n_offsets) if spec.continuous else None
        summary[task] = calibration.calibrate_task(task, seeds, errors, p.workers)
        timings[task] = round(time.perf_counter() - t0, 2)
        r = summary[task]
        log.info("%s: correct %.3f random %.3f%s tolerance %s (%.1f s)", task, r["correct_guess_success"],
                 r["random_guess_success"], f" wrong {r['wrong_guess_success']:.3f}" if "wrong_guess_success" in r else "",
                 r["tolerance"], timings[task])
        success_vs_error(task, r, out / f"{task}.png", unit="m" if spec.continuous else "")

    brick = None
    if "slide_brick" in p.tasks:
        brick = brick_table.check_table(p.brick_frictions, p.brick_heights, p.workers)
        brick_grid(brick, out / "slide_brick_grid.png")
        (out / "brick_grid.json").write_text(json.dumps(brick, indent=1, sort_keys=True) + "\n")
        summary["slide_brick"]["table_in_band"] = brick["table_in_band"]
        log.info("slide_brick: push-height table inside the re-measured band at %.0f%% of frictions",
                 100 * brick["table_in_band"])

    (out / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    with start_run(p.mlflow_experiment, run_name="calibrate", params={"calibrate": p.model_dump()}):
        import mlflow

        keys = ("correct_guess_success", "random_guess_success", "wrong_guess_success", "tolerance", "table_in_band")
        log_metrics_flat({t: {k: v for k, v in r.items() if k in keys and v is not None} for t, r in summary.items()})
        log_metrics_flat({"seconds": timings})
        mlflow.log_artifacts(str(out), artifact_path="calibration")
    log.info("wrote %s", out / "summary.json")


if __name__ == "__main__":
    main()
