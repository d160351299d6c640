"""Measure the Action Module on ground-truth videos, and refit its calibration with `--fit`.

Usage: python benchmarks/action.py --params params.yaml --raw data/raw --out reports/action/decoding.json \
           [--fit [--fit-on native|degraded]] [--calibration ise/action/calibration.json] [--max-per-task N] [--tasks T ...]

Per task, on dataset videos (at most `action_bench.max_per_task` successes and as many failures per split
group, drawn at random: `train` and `heldout` = val + test), for the native 128² frames and for frames
degraded to the generator's resolution (`action_bench.degrade_size`², area-downsampled, bicubic back up):
decoding error against the guess that produced each video (continuous: mean absolute error, share
within the calibration tolerance of `reports/calibration/summary.json`, and within ±4 mm for the brick;
discrete: exact match), the end-to-end success of executing the guess decoded from each *success*
video with the scripted controller (also split into videos of the correct guess and the others), and
seconds per decode. `--fit` first fits the calibration constants on the train videos' features and
writes them to `--calibration` (by default the committed `ise/action/calibration.json`, which the
`evaluate` stage depends on), each task at the resolution that file records for it (`fit_resolution`;
absent: native), or at `--fit-on` for every task measured. The committed file has slide brick fitted on
degraded frames (its plans' decoding follows the embedding better so, measured by the conditioning
stage: docs/results.md), the other tasks on native ones, so a plain `--fit` refits it as committed. This is a measurement, not a DVC stage: it reads `data/raw` and writes a
report, and the one product of it the pipeline uses, the calibration, is committed.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from ise.action import CALIBRATION_PATH, apply_calibration, extract_features, fit_calibration, load_calibration
from ise.action.calibration import fitted_data
from ise.constants import TASKS
from ise.data.index import load_frames, read_index, row_value
from ise.encoders import subsample_indices
from ise.envs import make_env, rollout
from ise.envs.spec import get_spec
from ise.params import load_section

log = logging.getLogger("action")
RESOLUTIONS = ("native", "degraded")


def fit_resolutions(tasks, recorded: dict[str, str], fit_on: str | None) -> dict[str, str]:
    """Per task, the frames its constants are fitted on: ``fit_on`` for all when given, else the
    resolution the calibration file records for the task (``fit_resolution``: "native" or "degraded to
    N²"), native when it records none."""
    if fit_on is not None:
        return {t: fit_on for t in tasks}
    return {t: "degraded" if recorded.get(t, "native").startswith("degraded") else "native" for t in tasks}


def degrade(plan: np.ndarray, size: int) -> np.ndarray:
    """Frames down to size² (area) and back up to their own size (bicubic): the generator's detail."""
    h, w = plan.shape[1:3]
    return np.stack([cv2.resize(cv2.resize(f, (size, size), interpolation=cv2.INTER_AREA), (w, h),
                                interpolation=cv2.INTER_CUBIC) for f in plan])


def measure_task(task, rows, raw, params, calib_fit_rows, calibration_path, fit, tolerance, degrade_size: int = 32,
                 fit_on: str = "native"):
    """Features → (fit, on the ``fit_on`` resolution's features) → decoded guesses, errors and end-to-end
    success for one task's rows."""
    frames = load_frames(rows, raw)
    # the real scene at the dataset's resolution: its depth and masks must match the videos' frames
    env = make_env(task, image_size=next(iter(frames.values())).shape[1])
    feats = {r: [] for r in RESOLUTIONS}
    seconds = []
    for _, row in tqdm(rows.iterrows(), total=len(rows), desc=f"decode {task}", leave=False):
        env.reset(seed=int(row.seed), options={"hidden": row_value(row, "hidden")})
        obs = env.observe("object")
        wrist = env.render_segmentation("wrist")
        goal = env.visible_state().get("goal")
        plan = frames[row.key][subsample_indices(len(frames[row.key]), 8)]
        for res in RESOLUTIONS:
            t0 = time.perf_counter()
            f, _ = extract_features(task, plan if res == "native" else degrade(plan, degrade_size),
                                    obs["depth"], obs["mask"], obs["cmat"], wrist_mask=wrist,
                                    goal=goal, params=params)
            feats[res].append(f)
            if res == "native":
                seconds.append(time.perf_counter() - t0)
    guesses = [row_value(r, "guess") for _, r in rows.iterrows()]
    calib = None
    if fit:
        sel = [i for i in range(len(rows)) if calib_fit_rows[i]]
        calib = fit_calibration(task, [feats[fit_on][i] for i in sel], [guesses[i] for i in sel])
    else:
        calib = load_calibration(calibration_path)[task]
    spec = get_spec(task)
    out = {"seconds_per_decode": {"mean": float(np.mean(seconds)), "p90": float(np.percentile(seconds, 90))}}
    success = rows["success"].to_numpy()
    correct = rows["correct"].to_numpy(bool)
    groups = {"heldout": (rows["split"] != "train").to_numpy(), "all": np.ones(len(rows), bool)}
    for res in RESOLUTIONS:
        decoded = [apply_calibration(task, f, calib) for f in feats[res]]
        e2e = np.full(len(rows), np.nan)
        for i in tqdm(np.nonzero(success)[0], desc=f"execute {task} {res}", leave=False):
            row = rows.iloc[i]
            env.reset(seed=int(row.seed), options={"hidden": row_value(row, "hidden")})
            e2e[i] = float(rollout(env, decoded[i], render=False).success)
        block = {}
        for gname, gsel in groups.items():
            block[gname] = _metrics(spec, decoded, guesses, success, correct, gsel, e2e, tolerance)
        out[res] = block
    env.close()
    return out, calib


def _metrics(spec, decoded, guesses, success, correct, sel, e2e, tolerance) -> dict:
    m = {"n_videos": int(sel.sum()), "n_success_videos": int((sel & success).sum())}
    for name, s in (("videos", sel), ("success_videos", sel & success), ("failure_videos", sel & ~success)):
        if not s.any():
            continue
        idx = np.nonzero(s)[0]
        if spec.continuous:
            err = np.abs(np.array([decoded[i] for i in idx]) - np.array([guesses[i] for i in idx]))
            m[name] = {"mae": float(err.mean()), "median_abs_error": float(np.median(err)),
                       "share_within_tolerance": float(np.mean(err <= tolerance + 1e-9))}
            if spec.name == "slide_brick":
                m[name]["share_within_0.004"] = float(np.mean(err <= 0.004 + 1e-9))
        else:
            m[name] = {"exact_match": float(np.mean([decoded[i] == guesses[i] for i in idx]))}
    ok = e2e[sel & success]
    m["end_to_end_success"] = float(np.mean(ok)) if len(ok) else None
    # Successful videos come in two kinds: the correct guess (the canonical attempt), and guesses one
    # grid step or more off it that still succeeded, at the edge of the success window, where a decoding
    # error towards the outside fails (push bar: 13.5 mm off, in a window of about ±15 mm).
    for name, s in (("correct_guess", sel & success & correct), ("other_guess", sel & success & ~correct)):
        m[f"end_to_end_success_{name}"] = float(np.mean(e2e[s])) if s.any() else None
        m[f"n_success_videos_{name}"] = int(s.sum())
    return m


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--out", default="reports/action/decoding.json")
    parser.add_argument("--calibration", default=str(CALIBRATION_PATH))
    parser.add_argument("--calibration-summary", default="reports/calibration/summary.json")
    parser.add_argument("--fit", action="store_true", help="fit the calibration on the train videos first")
    parser.add_argument("--fit-on", choices=RESOLUTIONS, default=None,
                        help="fit every measured task on the native frames or on frames degraded to "
                             "action_bench.degrade_size (the plans' detail); default: each task's fit_resolution "
                             "in --calibration (native where it records none)")
    parser.add_argument("--max-per-task", type=int, default=None, help="override action_bench.max_per_task")
    parser.add_argument("--tasks", nargs="+", default=None, choices=TASKS,
                        help="override action_bench.tasks; the other tasks keep their entries in --out and --calibration")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    p = load_section(args.params, "action")
    bench = load_section(args.params, "action_bench")
    cap = bench.max_per_task if args.max_per_task is None else args.max_per_task
    log.info("params: %s (max_per_task %d, fit %s)", p.model_dump(), cap, args.fit)
    cv2.setNumThreads(1)  # small crops: threads cost more than they give, and the CPU is shared
    tolerances = json.loads(Path(args.calibration_summary).read_text())
    index = read_index(Path(args.raw) / "index.parquet")
    rng = np.random.default_rng(p.seed)
    report, calibration, fitted_on = {}, {}, {}
    tasks = args.tasks or bench.tasks
    recorded = json.loads(Path(args.calibration).read_text()).get("fit_resolution", {}) \
        if Path(args.calibration).exists() else {}
    fit_on = fit_resolutions(tasks, recorded, args.fit_on)
    if args.fit:
        log.info("fitting on: %s", fit_on)
    for task in tasks:
        rows = index[index["task"] == task]
        if rows.empty:
            raise ValueError(f"task {task} has no episodes in {args.raw}/index.parquet: collect it first")
        parts = []
        for split in (rows[rows["split"] == "train"], rows[rows["split"] != "train"]):
            for group in (split[split["success"]], split[~split["success"]]):
                take = min(cap, len(group))
                parts.append(group.iloc[np.sort(rng.choice(len(group), size=take, replace=False))])
        sel = pd.concat(parts).sort_index().reset_index(drop=True)
        t0 = time.perf_counter()
        r, calib = measure_task(task, sel, Path(args.raw), p, (sel["split"] == "train").to_numpy(),
                                args.calibration, args.fit, tolerances.get(task, {}).get("tolerance") or 0.0,
                                bench.degrade_size, fit_on[task])
        if args.fit:
            r["fit_on"] = fit_on[task]
        r["tolerance"] = tolerances.get(task, {}).get("tolerance")
        r["n_train_videos"], r["seconds_total"] = int((sel["split"] == "train").sum()), round(time.perf_counter() - t0, 1)
        report[task], calibration[task] = r, calib
        fitted_on[task] = fitted_data(sel[sel["split"] == "train"])
        h = r["native"]["heldout"]
        log.info("%s: native heldout %s e2e %s | degraded heldout %s e2e %s | %.3f s/decode", task,
                 h.get("videos"), h["end_to_end_success"], r["degraded"]["heldout"].get("videos"),
                 r["degraded"]["heldout"]["end_to_end_success"], r["seconds_per_decode"]["mean"])
    if args.fit:  # tasks not measured now keep their constants
        path = Path(args.calibration)
        old = json.loads(path.read_text()) if path.exists() else {}
        # fitted_on_data: the videos each task was fitted on (ise.action.check_fitted_data compares a
        # collection with them); fit_resolution: per task, since a refit of some tasks keeps the others'
        what = {t: "native" if fit_on[t] == "native" else f"degraded to {bench.degrade_size}²" for t in calibration}
        path.write_text(json.dumps({"fitted_on": "train split ground-truth videos, at fit_resolution (absent: native 128²)",
                                    "fit_resolution": {**old.get("fit_resolution", {}), **what},
                                    "fitted_on_data": {**old.get("fitted_on_data", {}), **fitted_on},
                                    "params": p.model_dump(), "tasks": {**old.get("tasks", {}), **calibration}},
                                   indent=1, sort_keys=True) + "\n")
        log.info("wrote %s", args.calibration)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    old = json.loads(out.read_text()) if out.exists() else {}
    out.write_text(json.dumps({**old, **report}, indent=1, sort_keys=True) + "\n")
    log.info("wrote %s", args.out)


if __name__ == "__main__":
    main()
