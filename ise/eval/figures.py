"""The report's figure: success within k replans per task and variant (from :func:`ise.eval.report.summarise`)."""

from __future__ import annotations

import math
from pathlib import Path

from ise.plots import pyplot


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
