"""The numbers behind the regenerated tables (docs/design.md §5, §6): Table 1, runtime per replan and
success within k, beside the paper's.

Inputs are the evaluate stage's `reports/eval/<variant>/<task>.json` and the calibration summary (for
the information floor). `summarise` computes every number once into a JSON-able dict; the renderers
(:mod:`ise.eval.tables`: Markdown and LaTeX; :mod:`ise.eval.figures`: the success-within-k plot) only
format it, so the stage's `summary.json` holds exactly what the tables show. A missing file leaves its
cells "–" and is listed under `missing`; no number is ever filled in for it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ise.constants import (DISCRETE_TASKS, ISE_LATENTS, REPLANS_MEAN, REPLANS_SEM, SECONDS_COMPONENTS,
                           SECONDS_PER_REPLAN, SUCCESS_RATE, TASKS)
from ise.envs import get_spec, oracle_guess
from ise.eval import paper
from ise.eval.metrics import paired_difference
from ise.stats import mean_sem
                                          # time per replan, execution left out, like the paper's total

MISSING = "–"
RATIO = ("avdc", "ours")
"""The method ratio printed per task (the paper's overall AVDC / Ours is 1.31)."""
PAPER_COMPONENT = {"flow": "action"}
"""The paper's runtime keys under our names (its flow is our action module: flow + fit)."""
RUNTIME_COLUMNS = ("retrieve", "refine", "retrieve+refine", "sampler", "upsample", "reject", "action", "encode", "policy",
                   "execute", "total", "total_over_avdc", "per_attempt")
CELL_KEYS = (REPLANS_MEAN, REPLANS_SEM, SUCCESS_RATE, "n_trials", "unsolved", "max_attempts")


def load_results(eval_dir: Path, variants: Sequence[str], tasks: Sequence[str] = TASKS
                 ) -> tuple[dict[str, dict[str, dict]], list[str]]:
    """Read `<eval_dir>/<variant>/<task>.json`.

    Returns:
        results: variant → task → the record, only for files that exist.
        missing: `<variant>/<task>.json` of every absent file, in table order.
    """
    results: dict[str, dict[str, dict]] = {v: {} for v in variants}
    missing = []
    for v in variants:
        for t in tasks:
            path = Path(eval_dir) / v / f"{t}.json"
            if not path.exists():
                missing.append(f"{v}/{t}.json")
                continue
            record = json.loads(path.read_text())
            if (record.get("variant"), record.get("task")) != (v, t):
                raise ValueError(f"{path} holds variant {record.get('variant')!r} task {record.get('task')!r}")
            results[v][t] = record
    return results, missing


def information_floor(calibration: dict | None, tasks: Sequence[str] = TASKS) -> dict[str, dict]:
    """Information-theoretic floor of replans per task (design §5), with its inputs.

    Discrete tasks (two modes, uninformative first frame): 0.5, the first guess is right half the time
    and one failure reveals the mode. Continuous tasks: with sign feedback after each failure, a perfect
    agent bisects. After k failures the correct guess lies in an interval of width R / 2^k, and a guess
    inside it succeeds for sure once R / 2^k ≤ w, so floor = max(0, log2(R / w)), where

    - R = the span of correct guesses, max − min of `oracle_guess(task, θ)` over θ on a 201-point grid of
      the evaluation range [eval_low, eval_high]. This is not the policy's clip range guess_low..guess_high,
      which is wider than any correct guess (slide brick: 0.044 m of correct heights vs 0.107 m) and would
      give a higher, not-a-floor value.
    - w = hi − lo of the calibration's `tolerance_band`: the guess errors around the correct guess that
      still succeed, in the guess's units (2 · `tolerance` if the band is absent).

    Returns:
        task → {"floor": replans or None, "range": R, "band": w}. `floor` is None where the calibration
        has no band for a continuous task or the band is empty (the correct guess itself fails).
    """
    out = {}
    for task in tasks:
        if task in DISCRETE_TASKS:
            out[task] = {"floor": 0.5, "range": None, "band": None}
            continue
        spec = get_spec(task)
        guesses = [oracle_guess(task, th) for th in np.linspace(spec.eval_low, spec.eval_high, 201)]
        span = float(max(guesses) - min(guesses))
        r = (calibration or {}).get(task, {})
        if r.get("tolerance_band") is not None:
            band = float(r["tolerance_band"][1] - r["tolerance_band"][0])
        else:
            band = 2.0 * r["tolerance"] if r.get("tolerance") is not None else None
        floor = max(0.0, math.log2(span / band)) if band else None
        out[task] = {"floor": floor, "range": span, "band": band}
    return out


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def _runtime(records: dict[str, dict]) -> dict | None:
    """Seconds per replan by component, averaged over the tasks in `records`, plus retrieve+refine."""
    if not records:
        return None
    sec = [r[SECONDS_PER_REPLAN] for r in records.values()]
    keys = [k for k in SECONDS_COMPONENTS if any(k in s for s in sec)]
    out = {k: _mean([s[k] for s in sec if k in s]) for k in keys}
    if "retrieve" in out and "refine" in out:
        out["retrieve+refine"] = out["retrieve"] + out["refine"]
    if out.get("total") is not None:
        out["per_attempt"] = out["total"] + (out.get("execute") or 0.0)
    return out


def paired(results: dict[str, dict[str, dict]], a: str, b: str, tasks: Sequence[str] = TASKS) -> dict:
    """Per task the paired difference a − b of replans over the trials both ran (the first min(T_a, T_b):
    trial i is the same seed and θ for every variant); None where a record is missing or predates the
    per-trial seeds.

    Raises:
        ValueError: the two records' trial i were run on different seeds (not paired).
    """
    out = {}
    for t in tasks:
        ra, rb = results.get(a, {}).get(t), results.get(b, {}).get(t)
        if ra is None or rb is None or "seeds" not in ra or "seeds" not in rb:
            out[t] = None
            continue
        n = min(len(ra["replans"]), len(rb["replans"]))
        if ra["seeds"][:n] != rb["seeds"][:n]:
            raise ValueError(f"{a}/{t}.json and {b}/{t}.json ran different seeds: not paired "
                             "(were they evaluated with the same evaluate.seed_start?)")
        out[t] = paired_difference(ra["replans"][:n], rb["replans"][:n])
    return out


def _time_to_success(records: dict[str, dict], variant: str, tasks: Sequence[str]) -> dict:
    method = paper.TIME_TO_SUCCESS_METHOD.get(variant)
    out = {"tasks": {}, "paper": None if method is None else {"label": method, "tasks": paper.TIME_TO_SUCCESS[method]}}
    for t in tasks:
        r = records.get(t)
        out["tasks"][t] = None if r is None or "time_to_success_mean" not in r else {
            "mean": r["time_to_success_mean"], "sem": r["time_to_success_sem"], "n_trials": r["n_trials"],
            "censored": r["unsolved"] > 0}
    return out


def summarise(results: dict[str, dict[str, dict]], missing: list[str], variants: Sequence[str], reference: str,
              calibration: dict | None, tasks: Sequence[str] = TASKS,
              pairs: Sequence[tuple[str, str]] = (("avdc", "ours"),)) -> dict:
    """Every number of the tables, JSON-able (None where an input is missing).

    `all_normalised` = mean over tasks of (variant mean / `reference` mean on that task), as in the
    paper; None unless both have all tasks (a mean over fewer tasks would not be the paper's number).
    `paired`: for each of `pairs` whose variants are both in `variants` (the others are listed under
    `skipped_pairs`), :func:`paired` per task.
    """
    def normalised(num: str, den: str) -> float | None:
        a, b = results.get(num, {}), results.get(den, {})
        if not all(t in a and t in b for t in tasks):
            return None
        return _mean([a[t][REPLANS_MEAN] / b[t][REPLANS_MEAN] for t in tasks])

    table1 = {}
    for v in variants:
        row = paper.table1_row(v)
        table1[v] = {
            "tasks": {t: {k: results[v][t][k] for k in CELL_KEYS} if t in results[v] else None for t in tasks},
            "all_normalised": normalised(v, reference),
            "paper": None if row is None else {"label": row[0], "tasks": row[1], "all_normalised": row[2]},
        }
    beside = {paper.TABLE1_METHOD[v] for v in variants if v in paper.TABLE1_METHOD}  # shown under a measured row
    paper_only = {m: {"tasks": paper.TABLE1[m], "all_normalised": paper.TABLE1_OVERALL[m]}
                  for m in paper.TABLE1 if m not in beside}

    num, den = RATIO
    ratio_measured = {t: results[num][t][REPLANS_MEAN] / results[den][t][REPLANS_MEAN]
                      if t in results.get(num, {}) and t in results.get(den, {}) else None for t in tasks}
    ratio_measured["all"] = normalised(num, den)
    pnum, pden = paper.TABLE1_METHOD[num], paper.TABLE1_METHOD[den]
    ratio_paper = {t: paper.TABLE1[pnum][t][0] / paper.TABLE1[pden][t][0] for t in tasks}
    ratio_paper["all"] = paper.TABLE1_OVERALL[pnum] / paper.TABLE1_OVERALL[pden]

    runtime = {}
    for v in variants:
        method = paper.RUNTIME_METHOD.get(v)
        paper_rt = None if method is None else {
            "label": method, **{PAPER_COMPONENT.get(k, k): s for k, s in paper.RUNTIME[method].items()},
            "total_over_avdc": paper.RUNTIME[method]["total"] / paper.RUNTIME["AVDC"]["total"]}
        runtime[v] = {"measured": _runtime(results[v]), "n_tasks": len(results[v]), "paper": paper_rt}
    base = (runtime.get("avdc") or {}).get("measured")
    for v in variants:
        if runtime[v]["measured"] is not None and base and base["total"] > 0:
            runtime[v]["measured"]["total_over_avdc"] = runtime[v]["measured"]["total"] / base["total"]

    kept = [(a, b) for a, b in pairs if a in variants and b in variants]
    return {
        "tasks": list(tasks), "variants": list(variants), "reference": reference, "table1": table1,
        "paired": [{"a": a, "b": b, "tasks": paired(results, a, b, tasks)} for a, b in kept],
        "skipped_pairs": [[a, b] for a, b in pairs if (a, b) not in kept],
        "time_to_success": {v: _time_to_success(results[v], v, tasks) for v in variants},
        "execute_seconds": paper.EXECUTE_SECONDS,
        "paper_only": paper_only, "ratio": {"pair": list(RATIO), "measured": ratio_measured, "paper": ratio_paper},
        "floor": information_floor(calibration, tasks), "runtime": runtime, "missing": list(missing),
        "success_within_k": {v: {t: r.get("success_within_k") for t, r in results[v].items()} for v in variants},
    }


LATENT_ROWS = ("hipmdp_ac", "pearl_ac", "hipmdp_ise", "pearl_ise", "ours")
"""The latent-context appendix table's rows, in the paper's order."""


def latent_context_summary(results: dict[str, dict[str, dict]], tasks) -> dict:
    """``reports/tables/appendix.json``'s ``latent_context`` from the evaluate results (variant → task →
    ``reports/eval/<variant>/<task>.json``): {variant → {task → {"replans_mean", "replans_sem", "n_trials"}}},
    "normalised" (mean over tasks of variant / ours, as Table 1's), the paired differences against ours
    (same seeds and θ), the variants not run, and the paper's rows."""
    ours = results.get("ours", {})
    out: dict = {"normalised": {}, "paired_vs_ours": {}, "not_run": [], "paper": {}}
    for v in LATENT_ROWS:
        r = results.get(v, {})
        label = paper.LATENT_CONTEXT_METHOD[v]
        out["paper"][v] = {**paper.LATENT_CONTEXT[label], "normalised": paper.LATENT_CONTEXT_OVERALL[label]}
        if not all(t in r for t in tasks):
            out["not_run"].append(v)
            continue
        out[v] = {t: {REPLANS_MEAN: r[t][REPLANS_MEAN], REPLANS_SEM: r[t][REPLANS_SEM], "n_trials": r[t]["n_trials"]}
                  for t in tasks}
        if all(t in ours for t in tasks):
            out["normalised"][v] = float(np.mean([r[t][REPLANS_MEAN] / ours[t][REPLANS_MEAN] for t in tasks]))
            if v != "ours":  # the paper's first claim, per task and overall (normalised replans − ours' 1.0)
                d = paired_normalised(r, ours, ours, tasks, f"{v} and ours")
                out["paired_vs_ours"][v] = d["per_task"]
                out.setdefault("overall_vs_ours", {})[v] = d["normalised_difference"]
    for ise_v, ac_v in ISE_LATENTS.items():  # the paper's second claim: each -ISE needs fewer replans than its -AC
        if ise_v in out and ac_v in out and all(t in ours for t in tasks):
            out.setdefault("ise_vs_ac", {})[ise_v] = paired_normalised(results[ise_v], results[ac_v], ours, tasks,
                                                                       f"{ise_v} and {ac_v}")
    return out


def paired_normalised(a: dict, b: dict, ours: dict, tasks, what: str) -> dict:
    """a − b: per task paired over their common trials, and overall as the difference of their normalised
    replans, Σ_t (a_t − b_t) / ours_t / n_tasks, with the s.e. of that sum of the tasks' independent paired
    means (ours' means taken as fixed), separated at 2 s.e. With b = ours the overall is a's normalised
    replans − 1."""
    per_task, terms, var = {}, [], 0.0
    for t in tasks:
        per_task[t] = d = _pair(a[t], b[t], f"{what} on {t}")
        terms.append(d["mean"] / ours[t][REPLANS_MEAN])
        var += (d["sem"] / ours[t][REPLANS_MEAN]) ** 2
    mean, sem = float(np.mean(terms)), float(np.sqrt(var) / len(tasks))
    return {"per_task": per_task, "normalised_difference": {"mean": mean, "sem": sem, "separated": bool(abs(mean) > 2 * sem)}}


def _pair(a: dict, b: dict, what: str) -> dict:
    """a − b paired over their common first trials (two `reports/eval`-style records of one task)."""
    n = min(len(a["replans"]), len(b["replans"]))
    if a["seeds"][:n] != b["seeds"][:n]:
        raise ValueError(f"{what} ran different seeds: their trials do not pair")
    return paired_difference(a["replans"][:n], b["replans"][:n])


def _cell(record: dict, n: int) -> dict:
    """Replans mean ± s.e. and success rate over a record's first ``n`` trials."""
    replans, solved = record["replans"][:n], record["solved"][:n]
    mean, sem = mean_sem(replans)
    return {REPLANS_MEAN: mean, REPLANS_SEM: sem, "n_trials": len(replans), SUCCESS_RATE: float(np.mean(solved))}


def appearance_replans_summary(unseen: dict[str, dict[str, dict]], seen: dict[str, dict[str, dict]],
                               variants: Sequence[str], tasks: Sequence[str], appearance: str) -> dict:
    """Replanning on an unseen object appearance beside the default one (``reports/tables/appendix.json``'s
    ``appearance_replans``). ``unseen`` / ``seen``: variant → task → the evaluate-style record of the
    unseen-appearance trials and of the evaluate stage's (Table 1's) trials on the same seeds and θ.
    Returns {variant → {"unseen" | "seen" → {task → cell}, "unseen_minus_seen" → {task → paired}}}, with
    the seen cells over the same first T trials as the unseen ones, and where both avdc and ours ran,
    "avdc_minus_ours" → {"unseen" | "seen" → {task → paired}} (Table 1's comparison, on each appearance)."""
    out: dict = {"appearance": appearance, "variants": list(variants), "tasks": list(tasks), "missing_seen": [],
                 "max_replans": max(unseen[v][t]["max_attempts"] for v in variants for t in tasks) - 1}
    for v in variants:
        row: dict = {"unseen": {}, "seen": {}, "unseen_minus_seen": {}}
        for t in tasks:
            u = unseen[v][t]
            row["unseen"][t] = _cell(u, len(u["replans"]))
            s = seen.get(v, {}).get(t)
            if s is None:
                out["missing_seen"].append(f"{v}/{t}.json")
                continue
            if len(s["replans"]) < len(u["replans"]):
                raise ValueError(f"the evaluate stage's {v} on {t} ran {len(s['replans'])} trials, fewer than the "
                                 f"{len(u['replans'])} unseen-appearance trials: raise evaluate.n_trials_by_variant.{v} "
                                 "or lower appearance_replans.n_trials")
            row["seen"][t] = _cell(s, len(u["replans"]))
            row["unseen_minus_seen"][t] = _pair(u, s, f"{v} on {t} (unseen vs the evaluate stage's)")
        out[v] = row
    if "avdc" in variants and "ours" in variants:
        out["avdc_minus_ours"] = {
            "unseen": {t: _pair(unseen["avdc"][t], unseen["ours"][t], f"avdc and ours on {t}") for t in tasks},
            "seen": {t: _pair(seen["avdc"][t], seen["ours"][t], f"the evaluate stage's avdc and ours on {t}")
                     for t in tasks if t in seen.get("avdc", {}) and t in seen.get("ours", {})}}
    return out


MASKED_PAIRS = (("masked_l2", "l2"), ("masked_features", "features"))
"""The noisy-background claim "masking helps": each object-masked distance against its whole-frame one."""


def noisy_backgrounds_summary(rows: dict[str, dict[str, dict] | str], beside: dict[str, dict[str, dict]],
                              tasks: Sequence[str], background: str) -> dict:
    """The noisy-background table (``reports/tables/appendix.json``'s ``noisy_backgrounds``). ``rows``:
    rejection distance → task → the evaluate-style record of its trials, or a string saying why the row
    did not run; ``beside``: variant → task → record on the same scenes. Returns {"table": {row → {task →
    {replans_mean, replans_sem, n_trials, success_rate}}} (distances, then the variants beside),
    "not_run": {row → why}, "masking": {"<masked> − <whole>" → {task → paired}} and "minus_none": {row →
    {task → paired}} (a distance against no rejection), every pair over the same seeds, and the paper's
    rows beside ours}."""
    out: dict = {"background": background, "tasks": list(tasks), "rows": [*rows, *beside], "table": {},
                 "not_run": {}, "masking": {}, "minus_none": {}, "paper": {}}
    run = {d: r for d, r in rows.items() if not isinstance(r, str)}
    for d, r in rows.items():
        if isinstance(r, str):
            out["not_run"][d] = r
        else:
            out["table"][d] = {t: _cell(r[t], len(r[t]["replans"])) for t in tasks}
        ref = paper.NOISY_DISTANCE_ROW.get(d)
        out["paper"][d] = {"row": ref, **paper.NOISY_BACKGROUNDS[ref]} if ref else None
    for v, r in beside.items():
        out["table"][v] = {t: _cell(r[t], len(r[t]["replans"])) for t in tasks}
    for masked, whole in MASKED_PAIRS:
        if masked in run and whole in run:
            out["masking"][f"{masked} − {whole}"] = {t: _pair(run[masked][t], run[whole][t], f"{masked} and {whole} on {t}")
                                                    for t in tasks}
    if "none" in run:
        for d, r in run.items():
            if d != "none":
                out["minus_none"][d] = {t: _pair(r[t], run["none"][t], f"{d} and no rejection on {t}") for t in tasks}
    return out


def power_summary(results: dict[str, dict[str, dict]], variants: Sequence[str], tasks: Sequence[str],
                  pairs: Sequence[Sequence[str]], seed_start: int, table1: dict[str, dict[str, dict]] | None = None) -> dict:
    """``reports/power/summary.json`` (the `power` stage, `make power`): per variant and task the replans
    (mean ± s.e., T, success rate) of the fresh-seed trials, per pair a − b the paired difference per task
    (:func:`ise.eval.metrics.paired_difference`), and beside it the same pair on Table 1's trials where
    ``table1`` (the evaluate stage's records) has both: two independent measurements, not pooled.

    Raises:
        ValueError: a variant or task has no record, or a pair's two records ran different seeds.
    """
    missing = [f"{v}/{t}" for v in variants for t in tasks if t not in results.get(v, {})]
    if missing:
        raise ValueError(f"power: no records for {', '.join(missing)}")
    cells = {v: {t: _cell(results[v][t], len(results[v][t]["replans"])) for t in tasks} for v in variants}
    out: dict = {"seed_start": int(seed_start), "tasks": list(tasks), "variants": list(variants), "cells": cells,
                 "pairs": {}, "table1_pairs": {}}
    for a, b in pairs:
        name = f"{a} - {b}"
        out["pairs"][name] = paired(results, a, b, tasks)
        have = {t: d for t, d in paired(table1 or {}, a, b, tasks).items() if d is not None}
        if have:
            out["table1_pairs"][name] = have
    return out
