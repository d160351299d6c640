"""What the Action Module reads off generated plans, beside the real videos of the same scenes.

Usage: python benchmarks/plan_decoding.py [--models data/models] [--raw data/raw] \
           [--embeddings data/embeddings/pixels] [--params params.yaml] [--tasks push_bar pick_bar] \
           [--per-task 30] [--out reports/bench/plan_decoding.json]

Per task, on held-out (val + test) objects, each object's canonical success video (its correct
guess) and a plan made for the same real scene with that object's own canonical embedding (one
candidate, seed 0, the evaluation sampler and upsampler): both decoded against the real scene. For
the bar tasks the contact frame is read both ways, from frame 1 (`contact_frame`, the decoder's rule)
and from frame 0 (the rule before it), so their effect on the same plans is measured in one run.
Reported per task and rule: the decoded guess's signed and absolute error against the video's guess
(mean ± s.e.), the contact frames' histogram for real videos and plans, and per feature the mean
plan − real difference. Plans show what the generator gets wrong as the decoder sees it; real videos
decode with the errors of `benchmarks/action.py`.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import logging
import os
import platform
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ise.action import decode_plan, load_calibration
from ise.action.tasks import _bars
from ise.constants import TASKS, task_index
from ise.data.datamodule import model_states
from ise.data.embeddings import load_embeddings
from ise.data.index import load_frames, read_index, row_value
from ise.encoders import subsample_indices
from ise.envs import make_env
from ise.params import load_section
from ise.planning.planner import load_planner

log = logging.getLogger("plan_decoding")
BAR_TASKS = ("push_bar", "pick_bar")


@contextlib.contextmanager
def contact_rule(rule: str):
    """Decode with the bars' contact frame read from frame 1 (``frame1``, the decoder's) or 0."""
    saved = _bars.contact_frame
    if rule == "frame0":
        _bars.contact_frame = functools.partial(saved, reference=0)
    try:
        yield
    finally:
        _bars.contact_frame = saved


def _sem(x) -> float:
    x = np.asarray(x, float)
    return float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else 0.0


def measure_task(task: str, planner, raw: Path, emb_dir: Path, action, per_task: int) -> dict:
    emb = load_embeddings(emb_dir / f"{task}.npz")
    states = model_states(emb, planner.state_kind)
    row_of = {int(o): i for i, o in enumerate(emb["object_ids"])}
    index = read_index(raw / "index.parquet")
    canon = set(emb["canonical_key"].astype(str))
    rows = index[(index["task"] == task) & (index["split"] != "train") & index["key"].isin(canon)]
    rows = rows.sample(frac=1, random_state=0).head(per_task)
    if rows.empty:
        raise SystemExit(f"{task}: no held-out canonical videos in {raw}/index.parquet")
    frames = load_frames(rows, raw)
    env, calib = make_env(task), load_calibration()
    rules = ("frame1", "frame0") if task in BAR_TASKS else ("frame1",)
    out = {r: {"real": [], "plan": []} for r in rules}
    guesses = []
    for _, row in tqdm(rows.iterrows(), total=len(rows), desc=task, leave=False):
        env.reset(seed=int(row.seed), options={"hidden": row_value(row, "hidden")})
        obs = env.observe("object")
        kw = {"wrist_mask": env.render_segmentation("wrist"), "goal": env.visible_state().get("goal"),
              "params": action, "calibration": calib}
        real = frames[row.key][subsample_indices(len(frames[row.key]), 8)]
        state = states[row_of[int(row.object_id)]][None]
        plan = planner.plan(obs["rgb"], task_index(task), state, 1, 0)["frames"][0]
        guesses.append(row_value(row, "guess"))
        for r in rules:
            with contact_rule(r):
                for name, video in (("real", real), ("plan", plan)):
                    out[r][name].append(decode_plan(task, video, obs["depth"], obs["mask"], obs["cmat"], **kw))
    env.close()
    continuous = not isinstance(guesses[0], str)
    result = {"objects": len(rows), "continuous": continuous}
    for r, dec in out.items():
        block = {}
        for name in ("real", "plan"):
            g = [d.guess for d in dec[name]]
            if continuous:
                err = np.array(g, float) - np.array(guesses, float)
                block[name] = {"signed_error": float(err.mean()), "signed_error_sem": _sem(err),
                               "abs_error": float(np.abs(err).mean()), "abs_error_sem": _sem(np.abs(err))}
            else:
                wrong = np.array([a != b for a, b in zip(g, guesses)], float)
                block[name] = {"wrong": float(wrong.mean()), "wrong_sem": _sem(wrong)}
            if "contact_frame" in dec[name][0].features:
                k = np.array([d.features["contact_frame"] for d in dec[name]], int)
                block[name]["contact_frame_counts"] = np.bincount(k, minlength=8).tolist()
        block["feature_plan_minus_real"] = {
            f: float(np.mean([p.features[f] - q.features[f] for p, q in zip(dec["plan"], dec["real"])]))
            for f in dec["real"][0].features}
        result[r] = block
    return result


def main(argv: list[str] | None = None) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", default="data/models")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--embeddings", default="data/embeddings/pixels")
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--tasks", nargs="+", default=list(BAR_TASKS), choices=TASKS)
    parser.add_argument("--per-task", type=int, default=30)
    parser.add_argument("--out", default="reports/bench/plan_decoding.json")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    ev, action = load_section(args.params, "evaluate"), load_section(args.params, "action")
    planner = load_planner(Path(args.models), ev.upsample, ev.sampler())
    report = {"machine": platform.processor() or platform.machine(), "per_task": args.per_task,
              "sampler": ev.sampler(), "upsample": ev.upsample, "tasks": {}}
    for task in args.tasks:
        r = report["tasks"][task] = measure_task(task, planner, Path(args.raw), Path(args.embeddings), action,
                                                 args.per_task)
        for rule in ("frame1", "frame0"):
            if rule in r and r["continuous"]:
                p = r[rule]["plan"]
                if task in BAR_TASKS:
                    log.info("%s, contact from %s: plan error %+.4f ± %.4f (abs %.4f), contact frames plan %s "
                             "real %s", task, rule, p["signed_error"], p["signed_error_sem"], p["abs_error"],
                             p.get("contact_frame_counts"), r[rule]["real"].get("contact_frame_counts"))
                else:
                    log.info("%s: plan error %+.4f ± %.4f (abs %.4f), real videos %+.4f", task, p["signed_error"],
                             p["signed_error_sem"], p["abs_error"], r[rule]["real"]["signed_error"])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1) + "\n")
    log.info("wrote %s", out)


if __name__ == "__main__":
    main()
