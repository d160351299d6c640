"""The evaluation's trials with the old code path and the new one, in one run: same guesses, less time?

Usage: python benchmarks/evaluate_speed.py [--models data/models] [--embeddings data/embeddings]
           [--raw data/raw] [--params params.yaml] [--tasks T ...] [--trials 2] [--variants V ...]
           [--max-attempts M] [--out reports/bench/evaluate_speed.json]

For each task and trial seed (the evaluation's: `evaluate.seed_start + i`, θ from that seed) the
variants' trials run twice in this process, with one torch thread as in an evaluation worker:

- old: :func:`old_run_trial`, the trial loop as it was before this benchmark's change (one variant at
  a time, every execution rendered at 16 frames, every failure turned into a model clip, the action
  calibration read at every decode), kept here verbatim as the baseline, with a planner whose
  networks keep fp32 weights that bf16 autocast casts at every call (``cast_weights=False``);
- new: :func:`ise.planning.replanner.run_trials` (all variants of the trial together: attempt 0 made
  once for all of them, executions rendering only the frames that are read) with the evaluation's
  planner (networks with bf16 weights, :func:`ise.models.precision.bf16_weights`).

Both paths run without `evaluate.match_layout` and with `evaluate.refine_shared` false, which the old
loop predates: the first changes which embeddings condition the plans, the second also halves the
refinement's batch; both are method choices, measured by the evaluation itself, not engineering.

Old and new alternate which goes first from trial to trial, so that load drift on a shared machine
hits both alike. Every attempt's guess, success, chosen candidate and retrieved θ must be the same in
both (the run fails otherwise). Reported: wall seconds per attempt (all variants' attempts of all
trials) for each path and their ratio, and seconds per attempt by component (new: a shared attempt 0
counted once, divided by its variants). ``--models`` takes any `train` output directory, so the
engineering gain can be measured apart from a change of network (run it once per models dir).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import platform
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

log = logging.getLogger("evaluate_speed")
COMPONENTS = ("retrieve", "refine", "sampler", "upsample", "reject", "action", "execute")


def old_run_trial(ctx, v, p, seed: int, hidden, record: bool = False) -> dict:
    """The trial loop of `ise/planning/replanner.py:run_trial` before the speed-up (commit cd6a3d5)."""
    from collections import defaultdict

    import torch

    from ise.action import decode_plan
    from ise.constants import task_index
    from ise.envs import oracle_guess, rollout
    from ise.planning.planner import autocast
    from ise.planning.refine import gaussian_init, refine_embeddings
    from ise.planning.rejection import attract, reject
    from ise.planning.replanner import _py, _seed

    task_idx, env = task_index(ctx.task), ctx.env
    oracle = oracle_guess(ctx.task, hidden)
    env.reset(seed=seed, options={"hidden": hidden})
    obs = env.observe("object")
    wrist = env.render_segmentation("wrist")
    goal = env.visible_state().get("goal")
    first = obs["rgb"]
    failed_plans, failed_videos, failed_clips = [], [], []
    attempts, videos = [], []
    solved_at = None
    for attempt in range(p.max_attempts):
        sec = defaultdict(float)
        rng = np.random.default_rng(_seed(seed, attempt, 1))
        info: dict = {"attempt": attempt}
        n, states = (1 if attempt == 0 else v.n), None
        if attempt > 0 and v.belief == "retrieval":
            t0 = time.perf_counter()
            query = np.stack(failed_videos[-1:] if p.retrieval_query == "latest" else failed_videos)
            got = ctx.retriever.sample(query, n, p.tau, rng)
            states = got["states"]
            info["retrieved_hidden"] = [_py(h) for h in got["hidden"]]
            target_row = got["best_object_row"]
            sec["retrieve"] = time.perf_counter() - t0
        elif attempt > 0 and v.belief == "refine":
            t0 = time.perf_counter()
            init = gaussian_init(ctx.states, n, rng)
            clips = torch.stack(failed_clips[-1:] if p.retrieval_query == "latest" else failed_clips)
            with autocast(ctx.planner.bf16):
                states, losses = refine_embeddings(ctx.planner.module, clips, task_idx, init, p.refine_steps,
                                                   p.refine_lr, p.refine_batch,
                                                   torch.Generator().manual_seed(_seed(seed, attempt, 2)))
            info["refine_loss"] = [losses[0], losses[-1]] if losses else []
            sec["refine"] = time.perf_counter() - t0
        out = ctx.planner.plan(first, task_idx, states, n, _seed(seed, attempt, 0))
        sec.update(out["seconds"])
        t0 = time.perf_counter()
        cand = out["low"].numpy()
        if v.select == "reject" and n > 1:
            pick, score = reject(cand, failed_plans, ctx.kernel)
            info["reject_score"] = [float(s) for s in score]
        elif v.select == "attract" and n > 1 and states is not None:
            pick, score = attract(cand, ctx.canonical_videos[target_row], ctx.kernel)
            info["attract_distance"] = [float(s) for s in score]
        else:
            pick = 0
        sec["reject"] = time.perf_counter() - t0
        plan = out["frames"][pick]
        dec = decode_plan(ctx.task, plan, obs["depth"], obs["mask"], obs["cmat"], wrist_mask=wrist,
                          goal=goal, params=ctx.action_params)
        sec["action"] = dec.seconds["total"]
        t0 = time.perf_counter()
        env.reset(seed=seed, options={"hidden": hidden})
        ro = rollout(env, dec.guess, n_frames=16)
        sec["execute"] = time.perf_counter() - t0
        sec["total"] = sum(x for k, x in sec.items() if k != "execute")
        info.update({"guess": _py(dec.guess), "success": bool(ro.success), "n_candidates": n, "picked": pick,
                     "seconds": dict(sec)})
        if isinstance(oracle, str):
            info["guess_correct"] = dec.guess == oracle
        else:
            info["guess_error"] = float(dec.guess) - float(oracle)
        attempts.append(info)
        if record:
            videos.append({"candidates": out["frames"], "selected": pick, "execution": ro.frames})
        if ro.success:
            solved_at = attempt
            break
        failed_plans.append(cand[pick])
        failed_videos.append(ro.frames)
        failed_clips.append(ctx.planner.to_model_video(ro.frames))
    return {"seed": seed, "hidden": _py(hidden), "solved": solved_at is not None,
            "replans": solved_at if solved_at is not None else p.max_attempts - 1,
            "attempts": attempts, "videos": videos}


OUTCOME = ("guess", "success", "picked", "n_candidates", "retrieved_hidden")
"""The per-attempt fields that must agree between the two paths."""


def outcome(trial: dict) -> list[dict]:
    return [{k: a.get(k) for k in OUTCOME} for a in trial["attempts"]]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", default="data/models")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--raw", default="data/raw")
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--tasks", nargs="+", default=None, help="default: evaluate.tasks")
    parser.add_argument("--variants", nargs="+", default=None, help="default: evaluate.variants")
    parser.add_argument("--trials", type=int, default=2, help="trial seeds per task")
    parser.add_argument("--max-attempts", type=int, default=None, help="override evaluate.max_attempts")
    parser.add_argument("--out", default="reports/bench/evaluate_speed.json")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")

    from ise.envs.calibration import eval_hidden
    from ise.eval.evaluate import _init_worker, build_context
    from ise.params import load_section
    from ise.planning.planner import load_planner
    from ise.planning.replanner import run_trials, variant

    p = load_section(args.params, "evaluate")
    if args.max_attempts is not None:
        p = p.model_copy(update={"max_attempts": args.max_attempts})
    if p.match_layout:
        # the old loop predates match_layout: it would retrieve other embeddings, not be slower
        log.warning("evaluate.match_layout is true but the old loop predates it: both paths run without it "
                    "(the retrieved θ is the same; only the layout swap is left out)")
        p = p.model_copy(update={"match_layout": False})
    if p.refine_shared:
        # the old loop refines one draw per candidate: sharing one refined embedding changes the plans
        log.warning("evaluate.refine_shared is true but the old loop refines one embedding per candidate: "
                    "both paths run with refine_shared false")
        p = p.model_copy(update={"refine_shared": False})
    action = load_section(args.params, "action")
    paths = {"models": args.models, "embeddings": args.embeddings, "raw": args.raw,
             "weights": load_section(args.params, "encode").weights}
    _init_worker(paths, p, action)  # one torch / OpenCV thread, as in an evaluation worker
    # the old loop knows the video variants of retrieval, refinement and the null embedding only
    old_kinds = ("retrieval", "refine", "none")
    variants = [variant(name, p.n_candidates) for name in (args.variants or p.variants)]
    unknown = [v.name for v in variants if v.belief not in old_kinds]
    if args.variants and unknown:
        raise SystemExit(f"--variants {unknown}: the old loop has no such variant (it predates policies and -ISE)")
    variants = [v for v in variants if v.belief in old_kinds]
    p = p.model_copy(update={"variants": [v.name for v in variants]})
    tasks = args.tasks or list(p.tasks)

    wall = {"old": 0.0, "new": 0.0}
    spent = {"old": defaultdict(float), "new": defaultdict(float)}
    counts, mismatches, per_task = {"attempts": 0, "trials": 0}, [], {}
    planner = old_planner = None
    for task in tasks:
        ctx = build_context(task, paths, p, action, planner)
        planner = ctx.planner
        if old_planner is None:  # the old path's planner: fp32 weights that autocast casts at every call
            old_planner = load_planner(Path(args.models), p.upsample, p.sampler(), cast_weights=False)
        old_ctx = dataclasses.replace(ctx, planner=old_planner)
        per_task[task] = {"attempts": 0, "old_seconds": 0.0, "new_seconds": 0.0}
        for i in range(args.trials):
            seed = p.seed_start + i
            hidden = eval_hidden(task, seed)
            got = {}
            for path in (("old", "new") if i % 2 == 0 else ("new", "old")):
                t0 = time.perf_counter()
                if path == "old":
                    got[path] = {v.name: old_run_trial(old_ctx, v, p, seed, hidden) for v in variants}
                else:
                    got[path] = run_trials(ctx, variants, p, seed, hidden)
                dt = time.perf_counter() - t0
                wall[path] += dt
                per_task[task][f"{path}_seconds"] += dt
            for v in variants:
                old, new = got["old"][v.name], got["new"][v.name]
                if outcome(old) != outcome(new):
                    mismatches.append({"task": task, "seed": seed, "variant": v.name,
                                       "old": outcome(old), "new": outcome(new)})
                per_task[task]["attempts"] += len(old["attempts"])
                counts["attempts"] += len(old["attempts"])
                for a in old["attempts"]:
                    for c in COMPONENTS:
                        spent["old"][c] += a["seconds"].get(c, 0.0)
                for a in new["attempts"]:
                    for c in COMPONENTS:
                        spent["new"][c] += a["seconds"].get(c, 0.0) / a.get("shared_by", 1)
            counts["trials"] += len(variants)
            # written after every trial seed, so that a long run interrupted keeps what it measured
            report = _report(wall, spent, counts, mismatches, per_task, args, tasks, variants, p, planner)
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            Path(args.out).write_text(json.dumps(report, indent=1, sort_keys=True) + "\n")
            w = report["wall_seconds_per_attempt"]
            print(f"{task} seed {seed}: old {per_task[task]['old_seconds']:.1f} s, new {per_task[task]['new_seconds']:.1f} s "
                  f"so far ({per_task[task]['attempts']} attempts); overall new/old {w['ratio_new_over_old']:.3f}",
                  flush=True)
        ctx.env.close()

    for c, r in report["component_seconds_per_attempt"].items():
        print(f"  {c:9s} old {r['old']:.4f}  new {r['new']:.4f}" + (f"  ratio {r['ratio_new_over_old']:.3f}"
                                                                    if r["ratio_new_over_old"] is not None else ""))
    w = report["wall_seconds_per_attempt"]
    print(f"seconds per attempt: old {w['old']:.3f}, new {w['new']:.3f}, new/old {w['ratio_new_over_old']:.3f} "
          f"over {counts['attempts']} attempts; identical guesses: {report['identical_guesses']}; wrote {args.out}")
    if mismatches:
        raise SystemExit(f"{len(mismatches)} trials differ between the old and the new path (see {args.out})")


def _report(wall, spent, counts, mismatches, per_task, args, tasks, variants, p, planner) -> dict:
    import torch

    n = counts["attempts"]
    per_attempt = {path: {c: spent[path][c] / n for c in COMPONENTS} for path in spent}
    return {
        "identical_guesses": not mismatches,
        "mismatches": mismatches[:20],
        "n_attempts": n,
        "n_trials": counts["trials"],
        "wall_seconds_per_attempt": {"old": wall["old"] / n, "new": wall["new"] / n,
                                     "ratio_new_over_old": wall["new"] / wall["old"]},
        "component_seconds_per_attempt": {
            c: {"old": per_attempt["old"][c], "new": per_attempt["new"][c],
                "ratio_new_over_old": per_attempt["new"][c] / per_attempt["old"][c] if per_attempt["old"][c] else None}
            for c in COMPONENTS},
        "per_task": {t: {**r, "ratio_new_over_old": r["new_seconds"] / r["old_seconds"] if r["old_seconds"] else None}
                     for t, r in per_task.items()},
        "_meta": {"models": args.models, "tasks": tasks, "variants": [v.name for v in variants],
                  "trials_per_task": args.trials, "max_attempts": p.max_attempts, "torch_threads": torch.get_num_threads(),
                  "bf16": bool(planner.bf16), "machine": platform.processor() or platform.machine(),
                  "load_average": list(os.getloadavg())},
    }


if __name__ == "__main__":
    main()
