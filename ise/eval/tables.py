"""The report's tables as text: Table 1 (Markdown and LaTeX), the runtime table, the conditioning table.

Every function formats a dict computed elsewhere (:func:`ise.eval.report.summarise`, the conditioning
stage's summary) and computes nothing itself; captions say how the numbers were obtained.
"""

from __future__ import annotations

from ise.constants import APPEARANCE_ROWS, CONDITIONS, REPLANS_MEAN, REPLANS_SEM, SUCCESS_RATE
from ise.eval import paper
from ise.eval.report import LATENT_ROWS, MISSING, RUNTIME_COLUMNS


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
        "## Information floor (design §5)",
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
"""design §6's per-task ordering claims, each read off the paired difference (worse − better) of a pair."""


def _claim(d: dict | None) -> str:
    if d is None:
        return MISSING
    if d["mean"] > 0:
        return f"yes {SEPARATED}" if d["separated"] else "in the mean"
    return "no, reversed " + SEPARATED if d["separated"] else "no"


def _claims_md(s: dict) -> str:
    """design §6's claims as the tables above show them (no number of its own)."""
    by_pair = {(d["a"], d["b"]): d for d in s["paired"]}
    rows = [[name, *(_claim(by_pair[pair]["tasks"][t]) for t in s["tasks"])]
            for name, pair in CLAIMS if pair in by_pair]
    overall = {v: s["table1"][v]["all_normalised"] for v in ("ours", "ours_refine", "avdc") if v in s["table1"]}
    order = ("ours < ours_refine < avdc overall (normalised): "
             + (" < ".join(sorted(overall, key=overall.get)) + " measured" if None not in overall.values()
                and len(overall) == 3 else MISSING))
    table = _md_table(["claim", *(t.replace("_", " ") for t in s["tasks"])], rows) if rows else ""
    return "\n".join([
        "## design §6's claims, as measured",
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
        f"{paper.RUNTIME_GPU}. total_over_avdc = total / avdc total. `sampler` is the diffusion sampler's time "
        "(`evaluate.solver`: DDIM or DPM-Solver++; the paper's is DDIM). per_attempt = total + execute: the wall seconds of one "
        "attempt, its execution simulated. Seconds are those of the host that ran the trials (CPUs of one machine "
        "kind differ up to 4×; `docs/results.md` says which ran them): compare variants by total_over_avdc.",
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


def appearance_appendix(summary: dict) -> dict:
    """``reports/tables/appendix.json``'s ``appearance`` from the appearance stage's summary
    (``ise/eval/appearance.py``): {row → {task → {"error", "sem", "n"}}}, the paired differences and the
    paper's rows beside."""
    tasks = list(summary["tasks"])
    return {**{row: {t: summary["tasks"][t][row] for t in tasks} for row in APPEARANCE_ROWS},
            "unseen_minus_seen": {t: summary["tasks"][t]["unseen_minus_seen"] for t in tasks},
            "seen_minus_random": {t: summary["tasks"][t]["seen_minus_random"] for t in tasks},
            "unseen_minus_random": {t: summary["tasks"][t]["unseen_minus_random"] for t in tasks},
            "paper": {row: {t: paper.APPEARANCE[row][t] for t in tasks} for row in APPEARANCE_ROWS},
            "tau": summary["tau"], "encoder": summary["encoder"]}


def appearance_markdown(summary: dict) -> str:
    """The appendix's unseen-appearance table: ours (mean ± s.e.) beside the paper's, per task."""
    tasks = list(summary["tasks"])
    name = {"random": "Random", "seen": "ISE-Seen", "unseen": "ISE-Unseen"}
    n = {t: summary["tasks"][t]["seen"]["n"] for t in tasks}
    lines = ["## Retrieval under an unseen object appearance", "",
             f"Raw retrieval error of the hidden parameter (expected under the method's retrieval, τ = "
             f"{summary['tau']:g}, encoder `{summary['encoder']}`; |Δθ| on the bars (COM, m) and slide brick "
             f"(friction), mismatch rate on box and faucet), over fresh scenes with a wrong guess; seen and "
             f"unseen share every scene (same seed, θ, guess and motion). n = "
             + ", ".join(f"{t} {n[t]}" for t in tasks) + ". Paper's numbers in brackets (no s.e. given).", "",
             "| | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]
    for row in APPEARANCE_ROWS:
        cells = [f"{summary['tasks'][t][row]['error']:.4f} ± {summary['tasks'][t][row]['sem']:.4f} "
                 f"({paper.APPEARANCE[row][t]:.4f})" for t in tasks]
        lines.append(f"| {name[row]} | " + " | ".join(cells) + " |")
    for key, label in (("unseen_minus_seen", "Unseen − Seen (paired)"), ("seen_minus_random", "Seen − Random (paired)"),
                       ("unseen_minus_random", "Unseen − Random (paired)")):
        cells = []
        for t in tasks:
            d = summary["tasks"][t][key]
            cells.append(f"{d['mean']:+.4f} ± {d['sem']:.4f}{' *' if d['separated'] else ''}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "\\* separated from 0 at 2 s.e.", ""]
    return "\n".join(lines)


def triple_faucet_appendix(summary: dict) -> dict:
    """``reports/tables/appendix.json``'s ``triple_faucet`` from the triple-faucet stage's summary
    (``ise/eval/triple_faucet.py``): {size label → {"exact_match", "sem", "n"}}, "random" (mean ± s.e. over
    every size's queries), and beside them the ceiling per size and the paper's numbers."""
    sizes = summary["sizes"]
    out = {label: {"exact_match": s["exact_match"]["mean"], "sem": s["exact_match"]["sem"], "n": s["exact_match"]["n"],
                   "random": s["random"]["mean"], "ceiling": s["ceiling"]["mean"],
                   "minus_random_separated": bool(s["minus_random"]["separated"]),
                   **({"minus_previous": s["minus_previous"]} if "minus_previous" in s else {})}
           for label, s in sizes.items()}
    largest = sizes[summary["labels"][-1]]["random"]
    out["random"] = {"mean": largest["mean"], "sem": largest["sem"], "n": largest["n"],
                     "note": "the largest size's; every size's is in its entry"}
    out["paper"] = {**paper.TRIPLE_FAUCET, "random": {"mean": paper.TRIPLE_FAUCET_RANDOM[0],
                                                      "sem": paper.TRIPLE_FAUCET_RANDOM[1]}}
    return out


def triple_faucet_markdown(summary: dict) -> str:
    """The appendix's triple-faucet table: exact match (± s.e.) per dataset size beside random, the
    ceiling of what a failure shows, and the paper's numbers."""
    labels = summary["labels"]
    n = summary["sizes"][labels[0]]["exact_match"]["n"]
    pr = paper.TRIPLE_FAUCET_RANDOM
    lines = ["## Three faucets in sequence: exact match over dataset sizes", "",
             f"Exact-match rate of the retrieved object's three modes against the scene's (expected under the "
             f"method's retrieval, τ = {summary['tau']:g}, encoder `{summary['encoder']}`, PCA fitted per size), "
             f"over {n} fresh scenes with a wrong guess (the same queries for every size, so differences are "
             f"paired). Ceiling: the best any retrieval of these failures can reach (the video shows θ's letters "
             f"up to the first jam only). Paper: random {pr[0]:.4f} ± {pr[1]:.4f}.", "",
             "| (successes, failures) | exact match | random | − random (paired) | − previous size (paired) | ceiling | paper |",
             "|---|---|---|---|---|---|---|"]
    for label in labels:
        s = summary["sizes"][label]
        d = s["minus_random"]
        prev = s.get("minus_previous")
        prev_cell = f"{prev['mean']:+.4f} ± {prev['sem']:.4f}{' *' if prev['separated'] else ''}" if prev else "—"
        ref = paper.TRIPLE_FAUCET.get(label)
        lines.append(f"| {label} | {s['exact_match']['mean']:.4f} ± {s['exact_match']['sem']:.4f} | "
                     f"{s['random']['mean']:.4f} ± {s['random']['sem']:.4f} | "
                     f"{d['mean']:+.4f} ± {d['sem']:.4f}{' *' if d['separated'] else ''} | {prev_cell} | "
                     f"{s['ceiling']['mean']:.4f} | {'—' if ref is None else f'{ref:.4f}'} |")
    lines += ["", "\\* separated from 0 at 2 s.e.", ""]
    return "\n".join(lines)


def latent_context_markdown(table: dict, tasks) -> str:
    """The appendix's latent-context table: replans (± s.e., T) beside the paper's, and a − ours paired."""
    lines = ["## Latent-context baselines (HiP-MDP, PEARL)", "",
             "Replans until success (max 13), Table 1's trials (same seeds and θ); normalised: mean over tasks of "
             "variant / ours. Paper's numbers in brackets. -AC: latent-context actor-critic policies with a "
             "privileged dense reward (`ise/baselines/latent.py`); -ISE: their latent in place of retrieval. Paired "
             "rows' last column: the difference of the normalised replans, ± its s.e. (ours' means fixed).", "",
             "| method | " + " | ".join(tasks) + " | normalised |", "|---|" + "---|" * (len(tasks) + 1)]
    for v in LATENT_ROWS:
        ref = table["paper"][v]
        if v in table["not_run"]:
            lines.append(f"| {paper.LATENT_CONTEXT_METHOD[v]} | " + " | ".join(f"not run ({ref[t]:.2f})" for t in tasks)
                         + f" | – ({ref['normalised']:.2f}) |")
            continue
        cells = [f"{table[v][t][REPLANS_MEAN]:.2f} ± {table[v][t][REPLANS_SEM]:.2f} ({ref[t]:.2f})" for t in tasks]
        norm = table["normalised"].get(v)
        lines.append(f"| {paper.LATENT_CONTEXT_METHOD[v]} | " + " | ".join(cells)
                     + f" | {'–' if norm is None else f'{norm:.2f}'} ({ref['normalised']:.2f}) |")
    for v, pairs in table["paired_vs_ours"].items():
        cells = [f"{d['mean']:+.2f} ± {d['sem']:.2f}{' *' if d['separated'] else ''}" for d in (pairs[t] for t in tasks)]
        o = table.get("overall_vs_ours", {}).get(v)
        overall = f"{o['mean']:+.2f} ± {o['sem']:.2f}{' *' if o['separated'] else ''}" if o else ""
        lines.append(f"| {paper.LATENT_CONTEXT_METHOD[v]} − Ours (paired) | " + " | ".join(cells) + f" | {overall} |")
    for v, d in table.get("ise_vs_ac", {}).items():
        cells = [f"{x['mean']:+.2f} ± {x['sem']:.2f}{' *' if x['separated'] else ''}" for x in (d["per_task"][t] for t in tasks)]
        o = d["normalised_difference"]
        ac = paper.LATENT_CONTEXT_METHOD[v].replace("-ISE", "-AC")
        lines.append(f"| {paper.LATENT_CONTEXT_METHOD[v]} − {ac} (paired) | " + " | ".join(cells)
                     + f" | {o['mean']:+.2f} ± {o['sem']:.2f}{' *' if o['separated'] else ''} |")
    lines += ["", "\\* separated from 0 at 2 s.e.", ""]
    claims = latent_claims(table, tasks)
    if claims:
        lines += ["The paper's conclusions, as measured (a claim holds where its paired difference is separated at 2 s.e.):", ""]
        lines += [f"- {c}" for c in claims] + [""]
    return "\n".join(lines)


def latent_claims(table: dict, tasks) -> list[str]:
    """The latent-context table's two claims in words: ours needs fewer replans than each -AC policy (per
    task and overall), each -ISE fewer than its -AC (overall), from the paired differences."""
    out = []
    for v in ("hipmdp_ac", "pearl_ac"):
        pairs, d = table["paired_vs_ours"].get(v), table.get("overall_vs_ours", {}).get(v)
        if pairs is None or d is None:
            continue
        won = [t for t in tasks if pairs[t]["separated"] and pairs[t]["mean"] > 0]
        lost = [t for t in tasks if pairs[t]["separated"] and pairs[t]["mean"] < 0]
        overall = "yes" if d["separated"] and d["mean"] > 0 else ("reversed" if d["separated"] else "not separated")
        out.append(f"ours < {paper.LATENT_CONTEXT_METHOD[v]}: separated on {len(won)} of {len(tasks)} tasks"
                   + (f" ({', '.join(won)})" if won else "") + (f", reversed on {', '.join(lost)}" if lost else "")
                   + f"; overall {overall} ({d['mean']:+.2f} ± {d['sem']:.2f})")
    for v, d in table.get("ise_vs_ac", {}).items():
        n = d["normalised_difference"]
        ac = paper.LATENT_CONTEXT_METHOD[v].replace("-ISE", "-AC")
        verdict = "yes" if n["separated"] and n["mean"] < 0 else ("reversed" if n["separated"] else "not separated")
        out.append(f"{paper.LATENT_CONTEXT_METHOD[v]} < {ac} overall: {verdict} ({n['mean']:+.2f} ± {n['sem']:.2f})")
    return out


def appearance_replans_markdown(summary: dict) -> str:
    """The appendix's unseen-appearance replanning table: replans (± s.e., T) per variant on the unseen
    and on the default appearance (the same trials), unseen − seen and avdc − ours, paired by seed."""
    tasks, variants = summary["tasks"], summary["variants"]
    lines = ["## Replanning on an unseen object appearance", "",
             f"Replans until success (max {summary['max_replans']}), Table 1's trials (same seeds and θ) with the task object "
             f"`{summary['appearance']}` (a colour no training video has; dynamics unchanged) against the same trials "
             "in the default appearance (the evaluate stage's); the retrieval database, model and Action Module are "
             "the default pipeline's. Beyond the paper, which measures retrieval only.", "",
             "| | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]

    def diff(d):
        return f"{d['mean']:+.2f} ± {d['sem']:.2f}{' *' if d['separated'] else ''}"

    for v in variants:
        for row, label in (("unseen", "unseen"), ("seen", "default")):
            cells = [(lambda c: f"{c[REPLANS_MEAN]:.2f} ± {c[REPLANS_SEM]:.2f} (T = {c['n_trials']})")(summary[v][row][t])
                     if t in summary[v][row] else "–" for t in tasks]
            lines.append(f"| {v}, {label} | " + " | ".join(cells) + " |")
        cells = [diff(summary[v]["unseen_minus_seen"][t]) if t in summary[v]["unseen_minus_seen"] else "–" for t in tasks]
        lines.append(f"| {v}: unseen − default (paired) | " + " | ".join(cells) + " |")
    for row, label in (("unseen", "unseen"), ("seen", "default")):
        pairs = summary.get("avdc_minus_ours", {}).get(row)
        if pairs:
            lines.append(f"| avdc − ours, {label} (paired) | " + " | ".join(diff(pairs[t]) if t in pairs else "–"
                                                                          for t in tasks) + " |")
    lines += ["", "\\* separated from 0 at 2 s.e.", ""]
    return "\n".join(lines)


def noisy_backgrounds_markdown(summary: dict) -> str:
    """The appendix's noisy-background table: replans (± s.e., T) per rejection distance and task beside
    the paper's row, then "masking helps" (masked − whole-frame, paired) and each distance − none."""
    tasks = summary["tasks"]
    lines = ["## Replanning on noisy backgrounds, by rejection distance", "",
             f"Replans until success, Table 1's trials (same seeds and θ) with the background `{summary['background']}` "
             "(the table and floor repainted per scene; object, arm and dynamics unchanged). `none`: ours without "
             "rejection (one candidate); the others: ours with that `evaluate.reject_kernel`. Paper's row in brackets "
             "(`features` / `masked_features` are the encode stage's offline features in place of the paper's DINO).", "",
             "| distance | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]

    def diff(d):
        return f"{d['mean']:+.2f} ± {d['sem']:.2f}{' *' if d['separated'] else ''}"

    for row in summary["rows"]:
        ref = summary["paper"].get(row)
        out = []
        for t in tasks:
            bracket = f" [{ref['row']}: {ref[t]:.2f}]" if ref and t in ref else ""
            if row in summary["not_run"]:
                out.append(f"not run{bracket}")
                continue
            c = summary["table"][row][t]
            out.append(f"{c[REPLANS_MEAN]:.2f} ± {c[REPLANS_SEM]:.2f} (T = {c['n_trials']}){bracket}")
        lines.append(f"| {row} | " + " | ".join(out) + " |")
    for label, pairs in summary["masking"].items():
        lines.append(f"| {label} (paired) | " + " | ".join(diff(pairs[t]) for t in tasks) + " |")
    for row, pairs in summary["minus_none"].items():
        lines.append(f"| {row} − none (paired) | " + " | ".join(diff(pairs[t]) for t in tasks) + " |")
    lines += ["", "\\* separated from 0 at 2 s.e. (masking helps on a task where masked − whole-frame is negative "
              "and separated)."]
    for row, why in summary["not_run"].items():
        lines.append(f"`{row}` not run: {why.splitlines()[0]}")
    return "\n".join(lines + [""])


def door_markdown(t: dict) -> str:
    """The appendix's door table (``ise.eval.door.door_summary``): success after an initial failure (± s.e.)
    per method beside the paper's, the paired difference and the shared attempt 0."""
    rows = ["## The push-or-pull door: replanning once after an initial failure", "",
            "The paper's real-robot door (§5.6), simulated: a door that opens only by pushing or only by pulling "
            "(`open_door`), the joint model of its 20 videos beside the suite's (40 / 60 %), Gaussian noise "
            f"(σ = {t['first_frame_noise']:g}, model units) on the planner's first frame. "
            "Scenes whose attempt 0 (the null-embedding plan) failed; the naive planner replans without past "
            "information (the null embedding).", "",
            "| method | success after an initial failure | n | paper |", "|---|---|---|---|"]
    for method in ("ours", "naive"):
        r, p = t["methods"][method], t["paper"][method]
        rows.append(f"| {method} | {r['success']:.2f} ± {r['sem']:.2f} | {r['n']} | "
                    f"{p['success']:.2f} ({round(p['success'] * p['n'])} / {p['n']}) |")
    rows.append(f"| random policy knowing the two modes | {t['random_reference']:.2f} | | {t['random_reference']:.2f} |")
    lines = ["\n".join(rows), ""]
    d = t.get("ours_minus_naive")
    if d:
        lines.append(f"ours − naive, paired over the {d['n']} scenes: {d['mean']:+.2f} ± {d['sem']:.2f} "
                     f"({'separated' if d['separated'] else 'not separated'} at 2 s.e.). ")
    f = t["first_attempt"]
    lines.append(f"Attempt 0 (the shared null-embedding plan) succeeded in {f['success']:.2f} ± {f['sem']:.2f} of "
                 f"{t['n_scenes']} scenes; ours replans with n = {t['n_candidates']} candidates.")
    return "\n".join(lines) + "\n"


def power_markdown(summary: dict) -> str:
    """The appendix's larger-T table (`make power`): replans on fresh seeds, and each pair a − b paired,
    beside the same pair on Table 1's trials."""
    tasks = summary["tasks"]
    n = {summary["cells"][v][t]["n_trials"] for v in summary["variants"] for t in tasks}
    lines = ["## Table 1's pairs at a larger T, on fresh seeds", "",
             f"Replans until success (mean ± s.e.; success rate in brackets), T = {', '.join(map(str, sorted(n)))} "
             f"per cell on seeds from {summary['seed_start']} (disjoint from Table 1's), every other setting as "
             "the evaluate stage's. Pairs: a − b over the same seeds and θ, ± s.e. (n+ / n− / ties), beside the "
             "same pair on Table 1's trials: two independent measurements, not pooled.", "",
             "| method | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]
    for v in summary["variants"]:
        cells = [f"{c[REPLANS_MEAN]:.2f} ± {c[REPLANS_SEM]:.2f} ({c[SUCCESS_RATE]:.0%})"
                 for c in (summary["cells"][v][t] for t in tasks)]
        lines.append(f"| {v} | " + " | ".join(cells) + " |")

    def fmt(d: dict | None) -> str:
        if d is None:
            return MISSING
        return (f"{d['mean']:+.2f} ± {d['sem']:.2f}{' *' if d['separated'] else ''} "
                f"({d['n_pos']}+ {d['n_neg']}− {d['n_zero']}=; T = {d['n']})")

    for name, per_task in summary["pairs"].items():
        label = name.replace(" - ", " − ")
        lines.append(f"| {label} | " + " | ".join(fmt(per_task[t]) for t in tasks) + " |")
        t1 = summary["table1_pairs"].get(name, {})
        if t1:
            lines.append(f"| {label}, Table 1's trials | " + " | ".join(fmt(t1.get(t)) for t in tasks) + " |")
    lines += ["", "\\* separated from 0 at 2 s.e.", ""]
    return "\n".join(lines)
