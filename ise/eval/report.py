"""The regenerated tables (SPEC §5, §6): Table 1, runtime per replan and success within k, beside the paper's.

Inputs are the evaluate stage's `reports/eval/<variant>/<task>.json` and the calibration summary (for
the information floor). `summarise` computes every number once into a JSON-able dict; the renderers
(`main_markdown`, `main_latex`, `runtime_markdown`, `plot_success_within_k`) only format it, so the
stage's `summary.json` holds exactly what the tables show. A missing file leaves its cells "–" and is
listed under `missing`; no number is ever filled in for it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ise.constants import (CONDITIONS, DISCRETE_TASKS, REPLANS_MEAN, REPLANS_SEM, SECONDS_COMPONENTS,
                           SECONDS_PER_REPLAN, SUCCESS_RATE, TASKS)
from ise.envs import get_spec, oracle_guess
from ise.eval import paper
from ise.eval.metrics import paired_difference
                                          # time per replan, execution left out, like the paper's total
from ise.plots import pyplot

MISSING = "–"
RATIO = ("avdc", "ours")
"""The method ratio printed per task (the paper's overall AVDC / Ours is 1.31)."""
PAPER_COMPONENT = {"flow": "action"}
"""The paper's runtime keys under our names (its flow is our action module: flow + fit)."""
RUNTIME_COLUMNS = ("retrieve", "refine", "retrieve+refine", "ddim", "upsample", "reject", "action", "encode", "policy",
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
    """Information-theoretic floor of replans per task (SPEC §5), with its inputs.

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


# --- rendering -------------------------------------------------------------------------------------


def _num(x: float | None, fmt: str = "{:.2f}") -> str:
    return MISSING if x is None else fmt.format(x)


def _pm(mean: float, sem: float | None, pm: str) -> str:
    return f"{mean:.2f}" if sem is None else f"{mean:.2f}{pm}{sem:.2f}"


SEPARATED = "*"
"""Mark of a paired difference separated from 0 at 2 standard errors."""


def _trials(cells) -> str:
    """The T column: the trials per cell of a row (a range where its tasks differ)."""
    n = sorted({c["n_trials"] for c in cells if c is not None})
    return MISSING if not n else str(n[0]) if len(n) == 1 else f"{n[0]}–{n[-1]}"


def _diff(d: dict | None, pm: str) -> str:
    if d is None:
        return MISSING
    return f"{d['mean']:+.2f}{pm}{d['sem']:.2f}{' ' + SEPARATED if d['separated'] else ''}"


def _rows(s: dict, pm: str, pct: str) -> list[list[str]]:
    """Table 1 body: per variant its row and the paper's, the first paired difference, paper-only
    methods, then the floor. Columns: variant, T, one per task, all (normalised)."""
    rows = []
    for v, r in s["table1"].items():
        cells = [MISSING if c is None
                 else f"{_pm(c[REPLANS_MEAN], c[REPLANS_SEM], pm)} ({100 * c[SUCCESS_RATE]:.0f}{pct})"
                 for c in r["tasks"].values()]
        rows.append([v, _trials(r["tasks"].values()), *cells, _num(r["all_normalised"])])
        if r["paper"] is not None:
            p = r["paper"]
            rows.append([f"paper: {p['label']}", str(paper.TRIALS_PER_TASK),
                         *(_pm(*p["tasks"][t], pm) for t in s["tasks"]), _num(p["all_normalised"])])
    for d in s["paired"][:1]:
        diffs = d["tasks"].values()
        pairs = [None if x is None else {"n_trials": x["n"]} for x in diffs]
        rows.append([f"{d['a']} − {d['b']} (paired)", _trials(pairs), *(_diff(x, pm) for x in diffs), ""])
    for m, p in s["paper_only"].items():
        rows.append([f"paper: {m}", str(paper.TRIALS_PER_TASK), *(_pm(*p["tasks"][t], pm) for t in s["tasks"]),
                     _num(p["all_normalised"])])
    rows.append(["information floor", "", *(_num(s["floor"][t]["floor"]) for t in s["tasks"]), ""])
    return rows


def _paired_rows(s: dict) -> list[list[str]]:
    rows = []
    for d in s["paired"]:
        cells = [MISSING if x is None else
                 f"{_diff(x, ' ± ')} (n {x['n']}: {x['n_pos']}+ {x['n_neg']}− {x['n_zero']}=, p {x['sign_test_p']:.2g})"
                 for x in d["tasks"].values()]
        rows.append([f"{d['a']} − {d['b']}", *cells])
    return rows


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = [header, ["---"] * len(header), *rows]
    return "\n".join("| " + " | ".join(line) + " |" for line in lines) + "\n"


def _missing_md(missing: list[str]) -> str:
    if not missing:
        return "All evaluation files present.\n"
    return "Missing evaluation files (their cells show –):\n\n" + "".join(f"- `{m}`\n" for m in missing)


def _trials_note(s: dict) -> str:
    cells = [c for r in s["table1"].values() for c in r["tasks"].values() if c is not None]
    n = sorted({c["n_trials"] for c in cells})
    m = sorted({c["max_attempts"] for c in cells})
    return (f"Ours: n = {', '.join(map(str, n)) or MISSING} trials per cell, M = {', '.join(map(str, m)) or MISSING}; "
            f"paper: {paper.TRIALS_PER_TASK} trials per task, M = 14.")


def main_markdown(s: dict) -> str:
    """`main.md`: Table 1 with T, the paper's rows and the first paired difference; every paired
    difference with its sign test; the AVDC / Ours ratio; the floor's inputs; what is missing."""
    header = ["variant", "T", *(t.replace("_", " ") for t in s["tasks"]), "all (normalised)"]
    num, den = s["ratio"]["pair"]
    ratio_rows = [[src, *(_num(s["ratio"][src][t]) for t in [*s["tasks"], "all"])] for src in ("measured", "paper")]
    floor_rows = [[t.replace("_", " "), _num(f["range"], "{:.4g}"), _num(f["band"], "{:.4g}"), _num(f["floor"])]
                  for t, f in s["floor"].items()]
    return "\n".join([
        "# Table 1: replans until success",
        "",
        "Mean ± standard error over trials (0-based: first-attempt success = 0; an unsolved trial counts "
        "M − 1), success rate within M in brackets. `paper:` rows are the paper's Table 1 (Attract: its "
        f"ablation table). All (normalised): mean over tasks of mean / `{s['reference']}` mean. T: trials "
        "per cell (trial i has the same seed and θ for every variant). An unsolved trial's M − 1 is a "
        "censored count (it would have needed more), so a mean with unsolved trials is a lower bound. "
        + _trials_note(s) + _paired_note(s),
        "",
        _md_table(header, _rows(s, " ± ", " %")),
        "## Paired differences of replans (same seeds and θ)",
        "",
        "Per task, over the trials both variants ran: mean of d_i = a_i − b_i ± its standard error, "
        f"{SEPARATED} where |mean| > 2 s.e.; n pairs, how many d_i are positive / negative / zero, and "
        "the exact two-sided sign test's p. A negative difference means a needs fewer replans than b.",
        "",
        _md_table(["a − b", *(t.replace("_", " ") for t in s["tasks"])], _paired_rows(s)) if s["paired"]
        else "No pair has both variants in report.variants.\n",
        _claims_md(s),
        f"## Ratio {num} / {den} per task",
        "",
        "Our suite is our own implementation: the orderings and ratios between methods are what we compare.",
        "",
        _md_table(["source", *(t.replace("_", " ") for t in s["tasks"]), "all"], ratio_rows),
        "## Information floor (SPEC §5)",
        "",
        "Two-mode tasks: 0.5. Continuous tasks: log2(R / w), bisection with sign feedback; R = span of "
        "correct guesses over the evaluation θ range, w = width of the calibrated tolerance band "
        "(guess units).",
        "",
        _md_table(["task", "R", "w", "floor"], floor_rows),
        _missing_md(s["missing"]),
    ])


CLAIMS = (("ours < avdc per task", ("avdc", "ours")), ("retrieval helps", ("ours_no_retrieval", "ours")),
          ("rejection helps", ("ours_no_rejection", "ours")))
"""SPEC §6's per-task ordering claims, each read off the paired difference (worse − better) of a pair."""


def _claim(d: dict | None) -> str:
    if d is None:
        return MISSING
    if d["mean"] > 0:
        return f"yes {SEPARATED}" if d["separated"] else "in the mean"
    return "no, reversed " + SEPARATED if d["separated"] else "no"


def _claims_md(s: dict) -> str:
    """SPEC §6's claims as the tables above show them (no number of its own)."""
    by_pair = {(d["a"], d["b"]): d for d in s["paired"]}
    rows = [[name, *(_claim(by_pair[pair]["tasks"][t]) for t in s["tasks"])]
            for name, pair in CLAIMS if pair in by_pair]
    overall = {v: s["table1"][v]["all_normalised"] for v in ("ours", "ours_refine", "avdc") if v in s["table1"]}
    order = ("ours < ours_refine < avdc overall (normalised): "
             + (" < ".join(sorted(overall, key=overall.get)) + " measured" if None not in overall.values()
                and len(overall) == 3 else MISSING))
    table = _md_table(["claim", *(t.replace("_", " ") for t in s["tasks"])], rows) if rows else ""
    return "\n".join([
        "## SPEC §6's claims, as measured",
        "",
        f"From the paired differences: `yes {SEPARATED}` = the claimed ordering, separated at 2 s.e.; `in the "
        "mean` = the claimed ordering, not separated; `no` = not the claimed ordering (`reversed *`: the "
        "opposite, separated).",
        "",
        table + order,
        "",
    ])


def _paired_note(s: dict) -> str:
    if not s["paired"]:
        return ""
    d = s["paired"][0]
    return (f" Row `{d['a']} − {d['b']} (paired)`: mean ± s.e. of the per-trial difference over the trials "
            f"both ran, {SEPARATED} = separated from 0 at 2 s.e.")


def _tex(text: str) -> str:
    return (text.replace("%", r"\%").replace("_", r"\_").replace("&", r"\&").replace(MISSING, "--")
            .replace("−", "$-$"))


def main_latex(s: dict) -> str:
    """`main.tex`: Table 1 as a booktabs tabular (paper rows in italics)."""
    header = ["variant", "T", *(t.replace("_", " ") for t in s["tasks"]), "all (norm.)"]
    body = []
    for row in _rows(s, r" $\pm$ ", "%"):
        cells = [_tex(c) for c in row]
        if row[0].startswith("paper: "):
            cells = [rf"\textit{{{c}}}" if c else c for c in cells]
        body.append(" & ".join(cells) + r" \\")
    return "\n".join([
        r"% Table 1, regenerated: replans until success (mean $\pm$ s.e., success within M in brackets).",
        r"% Needs \usepackage{booktabs}.",
        rf"\begin{{tabular}}{{l{'c' * (len(header) - 1)}}}",
        r"\toprule",
        " & ".join(header) + r" \\",
        r"\midrule",
        *body,
        r"\bottomrule",
        r"\end{tabular}",
        "",
    ])


def _tts_rows(s: dict) -> list[list[str]]:
    rows = []
    for v, r in s["time_to_success"].items():
        cells = [MISSING if c is None else f"{'≥ ' if c['censored'] else ''}{c['mean']:.1f} ± {c['sem']:.1f}"
                 for c in r["tasks"].values()]
        rows.append([v, *cells])
        if r["paper"] is not None:
            rows.append([f"paper: {r['paper']['label']}",
                         *(_num(r["paper"]["tasks"].get(t), "{:.1f}") for t in s["tasks"])])
    return rows


def runtime_markdown(s: dict) -> str:
    """`runtime.md`: seconds per replan by component, averaged over tasks, beside the paper's; the
    expected time to first success per task and variant, beside the paper's push-bar figures."""
    rows = []
    for v, r in s["runtime"].items():
        m = r["measured"] or {}
        rows.append([f"{v} ({r['n_tasks']} tasks)", *(_num(m.get(c), "{:.3f}") for c in RUNTIME_COLUMNS)])
        if r["paper"] is not None:
            p = r["paper"]
            rows.append([f"paper: {p['label']}", *(_num(p.get(c), "{:.3f}") for c in RUNTIME_COLUMNS)])
    return "\n".join([
        "# Runtime per replan (s)",
        "",
        "Ours: `seconds_per_replan` averaged over the tasks present. `total` is the planning time per "
        "replan, execution left out, as in the paper (where a failed execution costs "
        f"≈ {paper.EXECUTE_SECONDS:.0f} s). The paper's flow is shown under action; its numbers are on an "
        f"{paper.RUNTIME_GPU}. total_over_avdc = total / avdc total. `ddim` is the sampler's time "
        "(`evaluate.solver`: DDIM or DPM-Solver++). per_attempt = total + execute: the wall seconds of one "
        "attempt on this machine, its execution simulated.",
        "",
        _md_table(["variant", *RUNTIME_COLUMNS], rows),
        "## Time to first success (s)",
        "",
        "Per trial: the planning time (`total` above: retrieval, refinement, DDIM, upsampling, selection, "
        "action decoding, as measured on this machine) of every attempt up to and including the "
        f"successful one, plus {s['execute_seconds']:.0f} s for every failed execution (the paper's cost of "
        "one on its robot; our simulated executions are not robot time); the successful execution is not "
        "counted. Mean ± s.e. over trials. An unsolved trial counts all M attempts' planning and M failed "
        "executions, so a mean over trials with an unsolved one (≥) is a lower bound. The paper's "
        "push-bar figures equal its replans × (planning per replan + 25 s), i.e. ours less one attempt's "
        "planning time; they were timed on an " + paper.RUNTIME_GPU + ".",
        "",
        _md_table(["variant", *(t.replace("_", " ") for t in s["tasks"])], _tts_rows(s)),
        _missing_md(s["missing"]),
    ])


VARIANT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink",
                   "tab:gray", "tab:olive", "tab:cyan")
"""Line colour of the i-th variant of `report.variants` in the success-within-k plot."""
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "<", ">")


def plot_success_within_k(s: dict, path: Path) -> None:
    """One panel per task: share of trials solved within k replans against k, one line per variant
    (its T in the legend), so each (variant, task) curve can be read off; the legend has its own panel."""
    plt = pyplot()
    n = len(s["tasks"])
    cols = min(3, n + 1)
    rows = math.ceil((n + 1) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    axes = axes.ravel()
    handles = {}
    for ax, task in zip(axes, s["tasks"]):
        for i, v in enumerate(s["variants"]):
            curve = s["success_within_k"][v].get(task)
            if curve is None:
                continue
            cell = s["table1"][v]["tasks"][task]
            line, = ax.step(range(len(curve)), curve, where="post", color=VARIANT_COLOURS[i % len(VARIANT_COLOURS)],
                            marker=MARKERS[i % len(MARKERS)], markersize=4, linewidth=1.6,
                            label=f"{v} (T = {cell['n_trials']})" if cell else v)
            handles.setdefault(v, line)
        ax.set_title(task.replace("_", " "), fontsize=11)
        ax.set_xlabel("k (replans)")
        ax.set_ylabel("solved within k")
        ax.set_ylim(-0.03, 1.03)
        ax.grid(True, alpha=0.3)
        m = max((len(c) for c in (s["success_within_k"][v].get(task) for v in s["variants"]) if c), default=0)
        if m:
            ax.set_xticks(range(0, m, max(1, m // 7)))
    legend_ax = axes[n]
    legend_ax.axis("off")
    if handles:
        legend_ax.legend(list(handles.values()), [h.get_label() for h in handles.values()], loc="center",
                         fontsize=10, frameon=False, title="variant (trials per task)")
    for ax in axes[n + 1:]:
        ax.axis("off")
    fig.suptitle("Success within k replans (an unsolved trial never counts)", fontsize=12)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


_LAYOUT_DISTANCE = {"object": "the object's first-frame mask", "frame": "the whole first frame"}


def conditioning_markdown(cond: dict) -> str:
    """``reports/tables/conditioning.md``: the conditioning stage's summary (``reports/conditioning/
    summary.json``: its ``params``, ``sampler`` and ``tasks``) as a caption and a table."""
    p, smp = cond["params"], cond.get("sampler") or {}
    steps = smp.get("steps") or "the model's"
    sampler = f"{smp.get('solver', 'ddim')}, {steps} {smp.get('spacing', 'leading')} steps" if smp else "the model's DDIM"
    return ("# Do plans depend on the state embedding?\n\n"
            f"One plan per object on {p['n_objects']} unseen layouts per task (scene seeds from {p['seed_start']}), "
            f"the same noise for each embedding (sampler: {sampler}, as `evaluate` plans), decoded and executed; "
            "mean ± standard error over objects. "
            "null: the null embedding (AVDC's first attempt); own: the object's own canonical embedding; "
            f"cross: a training object's with the same θ ({p['cross']} layout"
            f"{' by ' + _LAYOUT_DISTANCE[cond['layout_distance']] if p['cross'] == 'nearest' and cond.get('layout_distance') else ''}"
            "). val/loss gap: (null − embedding) "
            "/ null on the val clips.\n\n" + conditioning_table(cond["tasks"]))


def conditioning_table(summary: dict) -> str:
    """The conditioning measurement as a Markdown table.

    ``summary``: ``reports/conditioning/summary.json``'s ``tasks``. Per task and condition: executed
    success ± s.e., the decoded guess's error ± s.e. and its ratio to null's; the train stage's val/loss
    gaps (null − embedding, relative) beside them. A missing value shows "–".
    """
    def f(x, nd=2):
        return "–" if x is None else f"{x:.{nd}f}"

    lines = ["| task | objects | condition | success | guess error | error / null | success − null | val/loss gap |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for task, s in summary.items():
        err = "guess_abs_error" if s["continuous"] else "guess_wrong"
        unit = " m" if s["continuous"] else " (wrong mode)"
        val = s.get("val") or {}
        gaps = {"own": val.get("gap_own"), "cross": val.get("gap_cross")}
        for c in CONDITIONS:
            r = s[c]
            nd = 3 if s["continuous"] else 2
            row = [task if c == "null" else "", str(s["n_objects"]) if c == "null" else "", c,
                   f"{f(r['success'])} ± {f(r['success_sem'])}", f"{f(r[err], nd)} ± {f(r[f'{err}_sem'], nd)}{unit}",
                   "1" if c == "null" else f(r.get("error_over_null")),
                   "" if c == "null" else f"{r['success_minus_null']:+.2f} ± {f(r['success_minus_null_sem'])}"
                   if r.get("success_minus_null") is not None else "–",
                   "" if c == "null" else ("–" if gaps[c] is None else f"{100 * gaps[c]:+.1f} %")]
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"
