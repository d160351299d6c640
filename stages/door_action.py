"""DVC stage `door_action` (experiments/door/dvc.yaml): the door's Action Module, fitted and measured.

Usage: python stages/door_action.py --params params.yaml --raw data/door/raw --calibration data/door/calibration.json \
           --report reports/door/action.json

The read-out of `ise/action/tasks/open_door.py` (a threshold on the tracked door's y motion) is fitted
on the training videos of `--raw` (split `train`: the paper's 20) and written to `--calibration` in the
layout of `ise/action/calibration.json` (the door has no entry there: the default pipeline never
decodes a door). It is measured on the held-out layouts' videos (split `test`), their 8 plan frames
decoded as a plan would be, with the real first frame's depth and mask: exact match with the guess
that produced each success video, the share of failure videos whose door counts as still, and the
end-to-end success of executing the decoded guess of each held-out success video in its scene.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import time
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ise.action import apply_calibration, extract_features, fit_calibration, get_decoder
from ise.action.calibration import fitted_data
from ise.data.index import load_frames, read_index, row_value
from ise.encoders import subsample_indices
from ise.envs import make_env, rollout
from ise.params import load_section
from ise.stats import mean_sem
from ise.tracking import log_metrics_flat, start_run, stop_on_sigterm

TASK = "open_door"

log = logging.getLogger("door_action")


def door_features(rows, raw: Path, params) -> list[dict[str, float]]:
    """The decoder's features of each row's video (its 8 plan frames), with its scene's real first frame."""
    frames = load_frames(rows, raw, regenerate="make door")
    env = make_env(TASK, image_size=next(iter(frames.values())).shape[1])
    out = []
    for _, row in tqdm(rows.iterrows(), total=len(rows), desc="decode open_door", leave=False):
        env.reset(seed=int(row.seed), options={"hidden": row_value(row, "hidden")})
        first = env.observe("object")
        video = frames[row.key]
        feats, _ = extract_features(TASK, video[subsample_indices(len(video), 8)], first["depth"], first["mask"],
                                    first["cmat"], params=params)
        out.append(feats)
    env.close()
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--raw", default="data/door/raw")
    parser.add_argument("--calibration", default="data/door/calibration.json")
    parser.add_argument("--report", default="reports/door/action.json")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()
    p = load_section(args.params, "door")
    a = load_section(args.params, "action")
    raw = Path(args.raw)
    index = read_index(raw / "index.parquet")
    index = index[index["task"] == TASK].reset_index(drop=True)
    train, test = index[index["split"] == "train"].reset_index(drop=True), index[index["split"] == "test"].reset_index(drop=True)
    if train.empty or test.empty:
        raise ValueError(f"{raw}/index.parquet needs open_door videos in splits train and test (has "
                         f"{len(train)} and {len(test)}): run `make door` (its door_collect stage) first")
    t0 = time.perf_counter()
    f_train, f_test = door_features(train, raw, a), door_features(test, raw, a)
    guesses = [row_value(r, "guess") for _, r in train.iterrows()]
    calib = fit_calibration(TASK, f_train, guesses)
    still = get_decoder(TASK).readout.still
    succ, fail = test["success"].to_numpy(bool), ~test["success"].to_numpy(bool)
    decoded = [apply_calibration(TASK, f, calib) for f in f_test]
    match = np.array([d == row_value(r, "guess") for d, (_, r) in zip(decoded, test.iterrows())], float)
    still_fail = np.array([f["door_motion"] < still for f, s in zip(f_test, fail) if s], float)
    env = make_env(TASK)
    e2e = []
    for i in tqdm(np.nonzero(succ)[0], desc="execute decoded", leave=False):
        row = test.iloc[i]
        env.reset(seed=int(row.seed), options={"hidden": row_value(row, "hidden")})
        e2e.append(float(rollout(env, decoded[i], render=False).success))
    env.close()
    def stat(x) -> dict:
        m, s = mean_sem(x)
        return {"mean": m, "sem": s, "n": len(x)}

    report = {"calibration": calib, "n_train_videos": len(train), "n_test_videos": len(test),
              "success_videos_exact_match": stat(match[succ]), "failure_videos_still": stat(still_fail),
              "failure_videos_decoded_as_their_guess": stat(match[fail]),
              "end_to_end_success": stat(e2e), "seconds": round(time.perf_counter() - t0, 1)}
    Path(args.calibration).parent.mkdir(parents=True, exist_ok=True)
    Path(args.calibration).write_text(json.dumps(
        {"fitted_on": f"{raw} split train, native ground-truth videos", "fitted_on_data": {TASK: fitted_data(train)},
         "params": a.model_dump(), "tasks": {TASK: calib}}, indent=1, sort_keys=True) + "\n")
    Path(args.report).parent.mkdir(parents=True, exist_ok=True)
    Path(args.report).write_text(json.dumps(report, indent=1, sort_keys=True) + "\n")
    with start_run(p.mlflow_experiment, run_name="door: Action Module fit and held-out decoding",
                   params={"door": p.model_dump(), "action": a.model_dump()}):
        log_metrics_flat({k: report[k]["mean"] for k in ("success_videos_exact_match", "failure_videos_still",
                                                          "end_to_end_success")})
    log.info("threshold %.4f on %s (%s above); held out: success videos %.3f exact (%d), failures still %.3f (%d), "
             "end to end %.3f -> %s", calib["threshold"], calib["feature"], calib["above"],
             report["success_videos_exact_match"]["mean"], int(succ.sum()), report["failure_videos_still"]["mean"],
             int(fail.sum()), report["end_to_end_success"]["mean"], args.calibration)


if __name__ == "__main__":
    main()
