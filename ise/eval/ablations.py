"""The ablation sweeps' report (design §2, §6; params `sweeps`): the paper's Figure 5 and Attract vs Reject.

Reads the sweep stages' ``reports/sweeps/<axis>/<point>/summary.json`` (:mod:`stages.sweep`) and
computes, per axis and point: per task the replans mean ± s.e. and T, the paired difference against the
axis' default point (the evaluate section's own setting with variant `ours`: trial i of every point is
the same seed and θ, so d_i = point_i − default_i), and the normalised overall of Figure 5: the mean over
tasks of the point's mean ÷ the default point's, with the s.e. that the paired differences give
(√(Σ_t (s.e.(d_t) / default_t)²) / n_tasks; the default's own spread is not counted, as it divides
every point alike). :func:`markdown`, :func:`latex` and :func:`plot` format the result; they compute
nothing.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from ise.eval import paper
from ise.eval.metrics import paired_difference
from ise.plots import pyplot

MISSING = "–"

PAPER_FINDINGS: dict[str, str] = {
    "retrieval_rejection": "rejection and retrieval each help; both together best",
    "distance": "pixel L2 slightly better than DINOv2 (noisy backgrounds: Seg + L2 best)",
    "n_candidates": "n = 1 → 2 cuts replans ≈ 10 %; n = 2 … 5 about equal",
    "attract": "Attract 1.07 vs Reject 1.00 (normalised): rejecting failed plans beats attracting to a success",
    "data_scale": "28 % vs 100 % of the data (Ours): more data helps, most on slide brick (11.42 → 6.69)",
}
"""The paper's finding per sweep (its Figure 5, Attract vs Reject table and data-scale table)."""

FULL = "100%"
"""The data-scale point of the whole collection (the evaluate stage's results)."""

PAPER_POINTS: dict[str, dict[str, dict[str, float]]] = {
    "attract": {"attract": {**paper.ATTRACT_VS_REJECT["attract"], "normalised": paper.ATTRACT_VS_REJECT_OVERALL["attract"]},
                "ours": {**paper.ATTRACT_VS_REJECT["ours"], "normalised": paper.ATTRACT_VS_REJECT_OVERALL["ours"]}},
    # the paper gives the means only; the normalised is the mean of its per-task ratios, computed here
    "data_scale": {f"ours {round(100 * f)}%": {**m, "normalised": sum(m[t] / paper.SCALING[1.0][t] for t in m) / len(m)}
                   for f, m in paper.SCALING.items()},
}
"""The paper's numbers per sweep and point where it gives them (Figure 5 gives bars only)."""
PAPER_TRIALS: dict[str, int] = {"attract": 80}
"""Trials per task behind :data:`PAPER_POINTS`."""


def load_points(root: Path, axes: Mapping[str, object]) -> dict[str, list[dict]]:
    """Per axis of ``axes`` (params `sweeps.axes`), its points in params order: the stage's summary,
    or ``{"status": "not run"}`` where ``root/<axis>/<point>/summary.json`` is absent."""
    out = {}
    for name, axis in axes.items():
        points = []
        for value in axis.values:
            path = Path(root) / name / str(value) / "summary.json"
            if path.exists():
                points.append(json.loads(path.read_text()))
            else:
                points.append({"value": value, "status": "not run", "results": {}, "default": None})
        out[name] = points
    return out


def calibration_mismatch(mine: Mapping[str, str | None], reference: Mapping[str, str | None]) -> dict[str, str]:
    """The cells (keys of ``mine``, in its order) whose records' plans were decoded with another action
    calibration than ``reference``'s record of the cell (``action_calibration_sha1`` stamps): "another",
    or "unrecorded" where ``mine`` has no stamp and the reference has one (a record from before stamps; the
    calibration has changed since, slide brick's refit of 2026-12-21). Equal stamps match, both None
    included (a policy's record decodes no plans)."""
    out = {}
    for cell, stamp in mine.items():
        ref = reference.get(cell)
        if stamp != ref:
            out[cell] = "unrecorded" if stamp is None and ref is not None else "another"
    return out


def load_data_scale(full_eval: Path, subset_root: Path, variants: Sequence[str], label: str,
                    tasks: Sequence[str]) -> list[dict]:
    """The data-scale sweep's points, in the sweep stages' summary form: per variant, ``"<variant> 100%"``
    (the evaluate stage's results, ``full_eval/<variant>/<task>.json``) and ``"<variant> <label>"`` (the
    data-scale pipeline's, ``subset_root/eval/``; "not run" where absent), each subset point paired with
    its variant's 100 % point. The default point is ``ours 100%``."""
    subset_root = Path(subset_root)
    info_path = subset_root / "subset.json"
    info = json.loads(info_path.read_text()) if info_path.exists() else None
    points = []
    for v in variants:
        stamps = {}  # the action calibration each point's plans were decoded with, per task
        for point_label, root in ((FULL, Path(full_eval)), (label, subset_root / "eval")):
            results = {}
            for t in tasks:
                path = root / v / f"{t}.json"
                if path.exists():
                    r = json.loads(path.read_text())
                    results[t] = {k: r[k] for k in ("replans_mean", "replans_sem", "success_rate", "n_trials", "replans")}
                    stamps.setdefault(point_label, {})[t] = r.get("action_calibration_sha1")
            point = {"value": f"{v} {point_label}", "variant": v, "key": "data: every success, failures cut",
                     "default": v == "ours" and point_label == FULL, "results": results,
                     "status": "ok" if len(results) == len(tasks) else "not run"}
            if point_label != FULL:
                point["against"] = f"{v} {FULL}"
                mismatch = calibration_mismatch(stamps.get(label, {}), stamps.get(FULL, {}))
                other = [t for t, why in mismatch.items() if why == "another"]
                unknown = [t for t, why in mismatch.items() if why == "unrecorded"]
                if point["status"] != "ok":
                    point["detail"] = f"no results under {root}: run `make data-scale`"
                elif mismatch:  # plans decoded by another (or an unrecorded) calibration than the evaluate stage's
                    why = [f"its plans on {', '.join(other)} were decoded with another action calibration than "
                           f"the evaluate stage's (ise/action/calibration.json changed since)"] if other else []
                    why += [f"the action calibration its plans on {', '.join(unknown)} were decoded with is not "
                            f"recorded (results from before records carried it)"] if unknown else []
                    point.update(status="stale", results={}, detail="; ".join(why) + ": rerun `make data-scale`")
                elif info is not None:
                    point["episode_share"] = info["episode_share_all"]
            points.append(point)
    return points


def summarise(points: Mapping[str, list[dict]], tasks: Sequence[str]) -> dict:
    """``reports/tables/ablations.json``: {sweep: {"key", "variant", "default", "finding", "paper",
    "points": {label: {task: {"replans_mean", "replans_sem", "n_trials", "vs_default"[, "vs_against"]},
    "normalised", "normalised_sem", "status", "default"[, "against"]}}}}. A point with ``against`` (the
    data-scale subsets: the same variant on the whole data) is also paired with that point."""
    out = {}
    for name, pts in points.items():
        default = next((p for p in pts if p.get("default") and p.get("status") == "ok"), None)
        by_label = {str(p["value"]): p for p in pts if p.get("status") == "ok"}
        summary = {"key": next((p.get("key") for p in pts if p.get("key")), None), "default": None,
                   "finding": PAPER_FINDINGS.get(name), "paper": PAPER_POINTS.get(name), "points": {}}
        if default is not None:
            summary["default"] = str(default["value"])
        for p in pts:
            label = str(p["value"])
            cell: dict = {"status": p.get("status", "ok"), "default": bool(p.get("default")),
                          "variant": p.get("variant"), "normalised": None, "normalised_sem": None}
            if p.get("detail"):
                cell["detail"] = p["detail"]
            for extra in ("against", "episode_share"):
                if extra in p:
                    cell[extra] = p[extra]
            against = by_label.get(p.get("against"))
            ratios, ses = [], []
            for task in tasks:
                r = p.get("results", {}).get(task)
                if r is None:
                    continue
                c = {"replans_mean": r["replans_mean"], "replans_sem": r["replans_sem"], "n_trials": r["n_trials"],
                     "vs_default": None}
                d = default["results"].get(task) if default is not None else None
                if d is not None:
                    n = min(len(r["replans"]), len(d["replans"]))
                    c["vs_default"] = paired_difference(r["replans"][:n], d["replans"][:n])
                    if d["replans_mean"] > 0:
                        ratios.append(r["replans_mean"] / d["replans_mean"])
                        ses.append(c["vs_default"]["sem"] / d["replans_mean"])
                a = against["results"].get(task) if against is not None else None
                if a is not None:
                    n = min(len(r["replans"]), len(a["replans"]))
                    c["vs_against"] = paired_difference(r["replans"][:n], a["replans"][:n])
                cell[task] = c
            if ratios and len(ratios) == len(tasks):
                cell["normalised"] = sum(ratios) / len(ratios)
                cell["normalised_sem"] = math.sqrt(sum(s * s for s in ses)) / len(ses)
            summary["points"][label] = cell
        out[name] = summary
    return out


def _cell(c: dict | None, default: bool) -> str:
    if c is None:
        return MISSING
    s = f"{c['replans_mean']:.2f} ± {c['replans_sem']:.2f}"
    d = c.get("vs_against", c.get("vs_default"))
    if d is not None and not default:
        s += f" ({d['mean']:+.2f} ± {d['sem']:.2f}{' *' if d['separated'] else ''})"
    return s


def _number(x) -> str:
    return MISSING if x is None else f"{x:.2f}"


def _verdict(cell: dict, tasks: Sequence[str]) -> str:
    """Against the default point (or the point's ``against``): on how many tasks the point needs more /
    fewer replans at 2 s.e."""
    diffs = [cell[t].get("vs_against", cell[t]["vs_default"]) for t in tasks if isinstance(cell.get(t), dict)]
    diffs = [d for d in diffs if d]
    if not diffs:
        return MISSING
    worse = sum(d["separated"] and d["mean"] > 0 for d in diffs)
    better = sum(d["separated"] and d["mean"] < 0 for d in diffs)
    verdict = f"worse on {worse}, better on {better} of {len(diffs)}"
    return f"vs {cell['against']}: {verdict}" if cell.get("against") else verdict


def markdown(s: dict, tasks: Sequence[str]) -> str:
    lines = ["# Ablations (the paper's Figure 5 and Attract vs Reject)", "",
             "Replans until success, mean ± s.e. over T trials per task (trial i: Table 1's seed and θ). In "
             "brackets: the paired difference point − default point over the same trials, `*` where it is "
             "separated from 0 at 2 s.e. Normalised: the mean over tasks of the point's mean ÷ the default "
             "point's (the paper's Figure 5), ± the s.e. the paired differences give. The default point is the "
             "evaluate section's setting with variant `ours` (its trials are the evaluate stage's).", ""]
    for name, sw in s.items():
        lines += [f"## {name} ({sw['key']})", ""]
        if sw["finding"]:
            lines += [f"Paper: {sw['finding']}.", ""]
        paired = [c for c in sw["points"].values() if c.get("against")]
        if paired:
            shares = sorted({c["episode_share"] for c in paired if "episode_share" in c})
            share = f" (here {100 * shares[0]:.0f} % of the episodes)" if len(shares) == 1 else ""
            lines += [f"Points with a subset of the data{share}: the brackets and the last column compare them with "
                      "the same variant on the whole collection (same trials); the normalised column still divides by "
                      "the default point.", ""]
        header = ["point", "T", *[t.replace("_", " ") for t in tasks], "normalised", "against the default"]
        lines += ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
        for label, cell in sw["points"].items():
            name_cell = f"**{label}** (default)" if cell["default"] else label
            if cell["status"] != "ok":
                lines.append(f"| {name_cell} | {MISSING} | " + " | ".join(MISSING for _ in tasks)
                             + f" | {MISSING} | {cell['status']} |")
                continue
            ns = sorted({cell[t]["n_trials"] for t in tasks if isinstance(cell.get(t), dict)})
            t_col = MISSING if not ns else str(ns[0]) if len(ns) == 1 else f"{ns[0]}–{ns[-1]}"
            norm = MISSING if cell["normalised"] is None else f"{cell['normalised']:.2f} ± {cell['normalised_sem']:.2f}"
            lines.append(f"| {name_cell} | {t_col} | " + " | ".join(_cell(cell.get(t), cell["default"]) for t in tasks)
                         + f" | {norm} | {'–' if cell['default'] else _verdict(cell, tasks)} |")
        for label, ref in (sw["paper"] or {}).items():
            lines.append(f"| paper: {label} | {PAPER_TRIALS.get(name, MISSING)} | " + " | ".join(f"{ref[t]:.2f}" if t in ref else MISSING for t in tasks)
                         + f" | {_number(ref.get('normalised'))} | |")
        for label, cell in sw["points"].items():
            if cell.get("detail"):
                lines += ["", f"{label}: {cell['status']}: {cell['detail']}"]
        lines.append("")
    return "\n".join(lines)


def latex(s: dict, tasks: Sequence[str]) -> str:
    cols = "l" + "r" * (len(tasks) + 2)
    out = []
    for name, sw in s.items():
        out += [f"% {name}: {sw['key']}", f"\\begin{{tabular}}{{{cols}}}", "\\toprule",
                "point & T & " + " & ".join(t.replace("_", " ") for t in tasks) + " & normalised \\\\", "\\midrule"]
        for label, cell in sw["points"].items():
            lab = label.replace("_", "\\_") + (" (default)" if cell["default"] else "")
            if cell["status"] != "ok":
                out.append(f"{lab} & \\multicolumn{{{len(tasks) + 2}}}{{l}}{{{cell['status']}}} \\\\")
                continue
            ns = sorted({cell[t]["n_trials"] for t in tasks if isinstance(cell.get(t), dict)})
            vals = []
            for t in tasks:
                c = cell.get(t)
                if c is None:
                    vals.append(MISSING)
                    continue
                d = c.get("vs_against", c["vs_default"])
                star = "$^*$" if d is not None and d["separated"] and not cell["default"] else ""
                vals.append(f"{c['replans_mean']:.2f} $\\pm$ {c['replans_sem']:.2f}{star}")
            norm = MISSING if cell["normalised"] is None else f"{cell['normalised']:.2f}"
            out.append(f"{lab} & {ns[0] if ns else MISSING} & " + " & ".join(vals) + f" & {norm} \\\\")
        out += ["\\bottomrule", "\\end{tabular}", ""]
    return "\n".join(out)


def plot(s: dict, path: Path) -> None:
    """The paper's Figure 5 layout: one panel per sweep, the normalised replans of each point with its
    error bar (the default point is 1 by construction, drawn dark); the paper's values as crosses where
    it gives them."""
    plt = pyplot()
    names = list(s)
    fig, axes = plt.subplots(1, max(1, len(names)), figsize=(3.6 * max(1, len(names)), 3.4), squeeze=False)
    for ax, name in zip(axes[0], names):
        sw = s[name]
        labels = list(sw["points"])
        ys = [sw["points"][k]["normalised"] for k in labels]
        es = [sw["points"][k]["normalised_sem"] or 0.0 for k in labels]
        colours = ["tab:gray" if sw["points"][k]["default"] else "tab:blue" for k in labels]
        xs = range(len(labels))
        ax.bar([x for x, y in zip(xs, ys) if y is not None], [y for y in ys if y is not None],
               yerr=[e for e, y in zip(es, ys) if y is not None], capsize=3,
               color=[c for c, y in zip(colours, ys) if y is not None])
        for x, (k, y) in enumerate(zip(labels, ys)):
            if y is None:
                ax.text(x, 0.05, sw["points"][k]["status"], rotation=90, ha="center", va="bottom", fontsize=7)
        for x, k in enumerate(labels):
            ref = (sw["paper"] or {}).get(k)
            if ref and "normalised" in ref:  # one legend entry for the panel's crosses
                ax.plot(x, ref["normalised"], "x", color="tab:red", markersize=8,
                        label="paper" if "paper" not in ax.get_legend_handles_labels()[1] else None)
        ax.axhline(1.0, color="black", linewidth=0.8, linestyle=":")
        ax.set_xticks(list(xs))
        ax.set_xticklabels([k.replace("_", "\n").replace(" ", "\n") for k in labels], fontsize=8)
        ax.set_title(name.replace("_", " "), fontsize=10)
        ax.set_ylabel("replans ÷ default point")
        if any((sw["paper"] or {}).get(k) for k in labels):
            ax.legend(fontsize=7, loc="lower right")  # under the bars' tops, clear of the paper's crosses
    fig.suptitle("Ablations: replans until success, normalised by the default point (mean over tasks)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
