"""The report tables on synthetic eval files (test fixtures, not results) and the stage as a subprocess."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ise.constants import TASKS
from ise.eval import paper, report

ROOT = Path(__file__).resolve().parents[2]
M = 14
CALIBRATION = {  # fixture: tolerance bands in guess units, as the calibrate stage writes them
    "push_bar": {"tolerance": 0.01, "tolerance_band": [-0.01, 0.01]},
    "pick_bar": {"tolerance": 0.075, "tolerance_band": [-0.1, 0.075]},
    "slide_brick": {"tolerance": 0.005},
    "open_box": {"tolerance": None},
    "turn_faucet": {"tolerance": None},
}


def fake_record(variant: str, task: str, replans: list[int], seconds: dict[str, float] | None = None) -> dict:
    """An eval record in the evaluate stage's schema, consistent with `replans` (M − 1 = unsolved)."""
    r = np.asarray(replans)
    solved = r < M - 1
    return {
        "variant": variant, "task": task, "n_trials": len(r), "max_attempts": M,
        "replans_mean": float(r.mean()), "replans_sem": float(r.std(ddof=1) / np.sqrt(len(r))),
        "success_rate": float(solved.mean()), "unsolved": int((~solved).sum()),
        "replans": r.tolist(), "solved": solved.tolist(),
        "success_within_k": [float(((r <= k) & solved).mean()) for k in range(M)],
        "seconds_per_replan": seconds or {"retrieve": 0.1, "refine": 0.0, "ddim": 0.5, "upsample": 0.2,
                                          "reject": 0.3, "action": 0.4, "execute": 2.0, "total": 1.5},
        "seconds_per_trial": 10.0, "n_candidates": 2,
    }


def write(eval_dir: Path, record: dict) -> None:
    path = eval_dir / record["variant"] / f"{record['task']}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, sort_keys=True))


@pytest.fixture
def eval_dir(tmp_path):
    """ours: mean 2 on every task; avdc: mean 4, except 3 on push_bar; ours_refine lacks open_box."""
    d = tmp_path / "eval"
    for task in TASKS:
        write(d, fake_record("ours", task, [1, 2, 3]))
        write(d, fake_record("avdc", task, [3, 4, 5] if task != "push_bar" else [2, 3, 4]))
        if task != "open_box":
            write(d, fake_record("ours_refine", task, [0, 2, 13]))
    return d


def summary_of(eval_dir, variants=("avdc", "ours", "ours_refine"), calibration=CALIBRATION):
    results, missing = report.load_results(eval_dir, variants)
    return report.summarise(results, missing, variants, "ours", calibration)


def test_normalised_overall_is_the_mean_over_tasks_of_the_ratio_to_the_reference(eval_dir):
    s = summary_of(eval_dir)
    assert s["table1"]["ours"]["all_normalised"] == pytest.approx(1.0)
    assert s["table1"]["avdc"]["all_normalised"] == pytest.approx((1.5 + 4 * 2.0) / 5)
    assert s["ratio"]["measured"]["push_bar"] == pytest.approx(1.5)
    assert s["ratio"]["measured"]["all"] == pytest.approx(1.9)
    assert s["ratio"]["paper"]["all"] == pytest.approx(1.31)
    md = report.main_markdown(s)
    assert "| avdc | 3.00 ± 0.58 (100 %) | 4.00 ± 0.58 (100 %) |" in md
    assert "| paper: AVDC | 6.83 ± 0.27 |" in md and "| paper: CQL |" in md
    assert "1.90 |" in md


def test_missing_files_show_a_dash_and_are_listed_never_filled_in(eval_dir):
    s = summary_of(eval_dir, variants=("avdc", "ours", "ours_refine", "ours_no_retrieval"))
    assert s["table1"]["ours_refine"]["tasks"]["open_box"] is None
    assert s["table1"]["ours_refine"]["all_normalised"] is None  # four tasks are not the paper's overall
    assert s["missing"] == ["ours_refine/open_box.json"] + [f"ours_no_retrieval/{t}.json" for t in TASKS]
    md = report.main_markdown(s)
    row = next(line for line in md.splitlines() if line.startswith("| ours_refine |"))
    assert row.split(" | ")[4] == report.MISSING and row.endswith(f"| {report.MISSING} |")
    assert "- `ours_refine/open_box.json`" in md
    assert s["runtime"]["ours_no_retrieval"]["measured"] is None
    assert "ours_no_retrieval (0 tasks) | –" in report.runtime_markdown(s)


def test_load_results_rejects_a_file_in_the_wrong_place(tmp_path):
    write(tmp_path, fake_record("ours", "push_bar", [1, 2]))
    (tmp_path / "ours" / "push_bar.json").rename(tmp_path / "ours" / "pick_bar.json")
    with pytest.raises(ValueError, match="task 'push_bar'"):
        report.load_results(tmp_path, ["ours"], ["pick_bar"])


def test_information_floor_bisects_the_span_of_correct_guesses():
    f = report.information_floor(CALIBRATION)
    assert f["open_box"]["floor"] == f["turn_faucet"]["floor"] == 0.5
    # bars: correct contact = −0.9 θ, θ ∈ [−0.18, 0.18] → span 0.324 m
    assert f["push_bar"]["range"] == pytest.approx(0.324)
    assert f["push_bar"]["floor"] == pytest.approx(math.log2(0.324 / 0.02))
    assert f["pick_bar"]["floor"] == pytest.approx(math.log2(0.324 / 0.175))  # asymmetric band: full width
    assert f["slide_brick"]["band"] == pytest.approx(0.01)  # no band recorded: 2 · tolerance
    assert report.information_floor(None)["push_bar"]["floor"] is None


def test_runtime_averages_components_over_tasks_beside_the_paper(tmp_path):
    d = tmp_path / "eval"
    for task, ddim in zip(TASKS[:2], (1.0, 3.0)):
        sec = {"retrieve": 0.0, "refine": 0.0, "ddim": ddim, "upsample": 0.0, "reject": 0.0, "action": 1.0,
               "execute": 5.0, "total": ddim + 1.0}
        write(d, fake_record("avdc", task, [1, 2], sec))
    s = summary_of(d, variants=("avdc",))
    m = s["runtime"]["avdc"]["measured"]
    assert (m["ddim"], m["execute"], m["total"], m["total_over_avdc"]) == pytest.approx((2.0, 5.0, 3.0, 1.0))
    assert s["runtime"]["avdc"]["paper"] == {"label": "AVDC", "ddim": 0.777, "action": 1.564, "total": 2.341,
                                             "total_over_avdc": 1.0}
    assert "| paper: AVDC | – | – | – | 0.777 |" in report.runtime_markdown(s)


def test_latex_is_balanced_and_escaped(eval_dir):
    tex = report.main_latex(summary_of(eval_dir, variants=("avdc", "ours", "ours_refine", "attract")))
    assert tex.count("{") == tex.count("}")
    assert r"\begin{tabular}" in tex and tex.rstrip().endswith(r"\end{tabular}")
    body = [line for line in tex.splitlines() if line.endswith(r"\\")]
    assert len({line.count("&") for line in body}) == 1  # every row has the header's columns
    assert r"ours\_refine" in tex and r"\textit{paper: Attract (ablation)}" in tex
    assert "--" in tex and report.MISSING not in tex and "%)" not in tex.replace(r"\%)", "")


def test_paper_overall_is_the_mean_ratio_to_ours():
    """Pins the copied Table 1: each method's overall is its mean per-task ratio to Ours (to rounding)."""
    for method, rows in paper.TABLE1.items():
        ratio = np.mean([rows[t][0] / paper.TABLE1["Ours"][t][0] for t in TASKS])
        assert ratio == pytest.approx(paper.TABLE1_OVERALL[method], abs=0.015), method


def test_plot_is_written(eval_dir, tmp_path):
    path = tmp_path / "success_within_k.png"
    report.plot_success_within_k(summary_of(eval_dir), path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000


def test_report_stage_writes_every_output(eval_dir, tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text("report:\n  variants: [avdc, ours, ours_refine]\n  reference: ours\n")
    calibration = tmp_path / "calibration.json"
    calibration.write_text(json.dumps(CALIBRATION))
    out = tmp_path / "tables"
    subprocess.run([sys.executable, "stages/report.py", "--params", str(params), "--eval", str(eval_dir),
                    "--calibration", str(calibration), "--out", str(out)], cwd=ROOT, check=True, timeout=120)
    for name in ("main.md", "main.tex", "runtime.md", "success_within_k.png"):
        assert (out / name).stat().st_size > 0, name
    text = (out / "summary.json").read_text()
    summary = json.loads(text)
    assert text == json.dumps(summary, indent=1, sort_keys=True) + "\n"
    assert summary["missing"] == ["ours_refine/open_box.json"]
    assert summary["table1"]["avdc"]["all_normalised"] == pytest.approx(1.9)
