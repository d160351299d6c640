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
from ise.eval import figures, paper, report, tables

ROOT = Path(__file__).resolve().parents[2]
M = 14
CALIBRATION = {  # fixture: tolerance bands in guess units, as the calibrate stage writes them
    "push_bar": {"tolerance": 0.01, "tolerance_band": [-0.01, 0.01]},
    "pick_bar": {"tolerance": 0.075, "tolerance_band": [-0.1, 0.075]},
    "slide_brick": {"tolerance": 0.005},
    "open_box": {"tolerance": None},
    "turn_faucet": {"tolerance": None},
}


def fake_record(variant: str, task: str, replans: list[int], seconds: dict[str, float] | None = None,
                seed_start: int = 200_000) -> dict:
    """An eval record in the evaluate stage's schema, consistent with `replans` (M − 1 = unsolved)."""
    r = np.asarray(replans)
    solved = r < M - 1
    tts = (r + 1) * 1.5 + 25.0 * (r + ~solved)  # 1.5 s planning per attempt; failed executions before success
    return {
        "seeds": list(range(seed_start, seed_start + len(r))),
        "time_to_success": tts.tolist(), "time_to_success_mean": float(tts.mean()),
        "time_to_success_sem": float(tts.std(ddof=1) / np.sqrt(len(r))), "execute_seconds": 25.0,
        "variant": variant, "task": task, "n_trials": len(r), "max_attempts": M,
        "replans_mean": float(r.mean()), "replans_sem": float(r.std(ddof=1) / np.sqrt(len(r))),
        "success_rate": float(solved.mean()), "unsolved": int((~solved).sum()),
        "replans": r.tolist(), "solved": solved.tolist(),
        "success_within_k": [float(((r <= k) & solved).mean()) for k in range(M)],
        "seconds_per_replan": seconds or {"retrieve": 0.1, "refine": 0.0, "sampler": 0.5, "upsample": 0.2,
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
    md = tables.main_markdown(s)
    assert "| avdc | 3 | 3.00 ± 0.58 (100 %) | 4.00 ± 0.58 (100 %) |" in md
    assert "| paper: AVDC | 400 | 6.83 ± 0.27 |" in md and "| paper: CQL | 400 |" in md
    assert "1.90 |" in md


def test_missing_files_show_a_dash_and_are_listed_never_filled_in(eval_dir):
    s = summary_of(eval_dir, variants=("avdc", "ours", "ours_refine", "ours_no_retrieval"))
    assert s["table1"]["ours_refine"]["tasks"]["open_box"] is None
    assert s["table1"]["ours_refine"]["all_normalised"] is None  # four tasks are not the paper's overall
    assert s["missing"] == ["ours_refine/open_box.json"] + [f"ours_no_retrieval/{t}.json" for t in TASKS]
    md = tables.main_markdown(s)
    row = next(line for line in md.splitlines() if line.startswith("| ours_refine |"))
    assert row.split(" | ")[5] == report.MISSING and row.endswith(f"| {report.MISSING} |")
    assert "- `ours_refine/open_box.json`" in md
    assert s["runtime"]["ours_no_retrieval"]["measured"] is None
    assert "ours_no_retrieval (0 tasks) | –" in tables.runtime_markdown(s)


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
        sec = {"retrieve": 0.0, "refine": 0.0, "sampler": ddim, "upsample": 0.0, "reject": 0.0, "action": 1.0,
               "execute": 5.0, "total": ddim + 1.0}
        write(d, fake_record("avdc", task, [1, 2], sec))
    s = summary_of(d, variants=("avdc",))
    m = s["runtime"]["avdc"]["measured"]
    assert (m["sampler"], m["execute"], m["total"], m["total_over_avdc"]) == pytest.approx((2.0, 5.0, 3.0, 1.0))
    assert m["per_attempt"] == pytest.approx(8.0)  # planning 3 + execution 5
    assert s["runtime"]["avdc"]["paper"] == {"label": "AVDC", "sampler": 0.777, "action": 1.564, "total": 2.341,
                                             "total_over_avdc": 1.0}
    assert "| paper: AVDC | – | – | – | 0.777 |" in tables.runtime_markdown(s)


def test_latex_is_balanced_and_escaped(eval_dir):
    tex = tables.main_latex(summary_of(eval_dir, variants=("avdc", "ours", "ours_refine", "attract")))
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


def _pixels_of(path: Path, colour: str) -> int:
    """How many pixels of the PNG at ``path`` have (to 8 levels per channel) the matplotlib ``colour``."""
    import matplotlib.colors as mcolors
    import matplotlib.image as mimage

    img = mimage.imread(path)[..., :3]
    return int((np.abs(img - np.asarray(mcolors.to_rgb(colour))) < 8 / 255).all(axis=-1).sum())


def test_plot_draws_a_curve_per_variant_and_task(eval_dir, tmp_path):
    s = summary_of(eval_dir)
    path = tmp_path / "success_within_k.png"
    figures.plot_success_within_k(s, path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    counts = [_pixels_of(path, c) for c in figures.VARIANT_COLOURS[:3]]
    assert min(counts) > 500, counts  # each variant's lines are drawn (ours_refine: on 4 of the 5 panels)
    empty = summary_of(eval_dir)
    empty["success_within_k"] = {v: {} for v in empty["variants"]}
    figures.plot_success_within_k(empty, tmp_path / "empty.png")
    assert max(_pixels_of(tmp_path / "empty.png", c) for c in figures.VARIANT_COLOURS[:3]) < 20
    one = summary_of(eval_dir)
    one["success_within_k"]["ours_refine"] = {"push_bar": one["success_within_k"]["ours_refine"]["push_bar"]}
    figures.plot_success_within_k(one, tmp_path / "one.png")
    assert 0 < _pixels_of(tmp_path / "one.png", figures.VARIANT_COLOURS[2]) < counts[2] / 2


def test_paired_difference_over_the_shared_trials_with_a_sign_test(tmp_path):
    from ise.eval.metrics import paired_difference

    d = paired_difference([5, 4, 6, 3, 5, 13], [3, 4, 2, 1, 2, 1])
    assert d["mean"] == pytest.approx(23 / 6) and (d["n_pos"], d["n_neg"], d["n_zero"]) == (5, 0, 1)
    assert d["sign_test_p"] == pytest.approx(2 / 32) and d["separated"]  # 5 of 5 non-zero positive
    assert paired_difference([1, 2], [1, 2]) == {"n": 2, "mean": 0.0, "sem": 0.0, "separated": False, "n_pos": 0,
                                                 "n_neg": 0, "n_zero": 2, "sign_test_p": 1.0}
    assert not paired_difference([3, 1, 2, 0], [1, 2, 1, 1])["separated"]  # d = 2, −1, 1, −1: mean 0.25 ± 0.75
    with pytest.raises(ValueError, match="same number"):
        paired_difference([1, 2], [1])

    d = tmp_path / "eval"
    for task in TASKS:
        write(d, fake_record("avdc", task, [5, 4, 6, 3, 5, 13, 7, 7]))  # T = 8: only the first 6 are paired
        write(d, fake_record("ours", task, [3, 4, 2, 1, 2, 1]))
    s = summary_of(d, variants=("avdc", "ours"))
    (pair,) = s["paired"]
    assert pair["a"] == "avdc" and pair["tasks"]["push_bar"]["n"] == 6
    assert pair["tasks"]["push_bar"]["mean"] == pytest.approx(23 / 6)
    md = tables.main_markdown(s)
    assert "| avdc | 8 |" in md and "| ours | 6 |" in md
    assert "| avdc − ours (paired) | 6 | +3.83 ± 1.72 * |" in md
    assert "| avdc − ours | +3.83 ± 1.72 * (n 6: 5+ 0− 1=, p 0.062) |" in md
    assert r"avdc $-$ ours (paired)" in tables.main_latex(s)
    assert "| ours < avdc per task | yes * | yes * |" in md
    assert "ours < ours_refine < avdc overall (normalised): –" in md  # ours_refine not evaluated here
    write(d, fake_record("ours", "push_bar", [3, 4, 2, 1, 2, 1], seed_start=300_000))
    with pytest.raises(ValueError, match="different seeds: not paired"):
        summary_of(d, variants=("avdc", "ours"))


def test_time_to_first_success_beside_the_papers_push_bar_figures(eval_dir):
    s = summary_of(eval_dir)
    cell = s["time_to_success"]["ours_refine"]["tasks"]["push_bar"]  # replans 0, 2, 13 (the last unsolved)
    assert cell["censored"] and cell["mean"] == pytest.approx(np.mean([1.5, 4.5 + 50, 21 + 350]))
    assert s["time_to_success"]["avdc"]["paper"] == {"label": "AVDC", "tasks": {"push_bar": 186.5}}
    md = tables.runtime_markdown(s)
    assert "| paper: AVDC | 186.5 | – |" in md and "| paper: Ours | 176.8 |" in md
    row = next(line for line in md.splitlines() if line.startswith("| ours_refine | ≥ "))
    assert row.split(" | ")[4] == report.MISSING  # open_box missing


def test_report_stage_writes_every_output(eval_dir, tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text("report:\n  variants: [avdc, ours, ours_refine]\n  reference: ours\n")
    calibration = tmp_path / "calibration.json"
    calibration.write_text(json.dumps(CALIBRATION))
    out = tmp_path / "tables"
    subprocess.run([sys.executable, "stages/report.py", "--params", str(params), "--eval", str(eval_dir),
                    "--calibration", str(calibration), "--conditioning", str(tmp_path / "none.json"),
                    "--sweeps", str(tmp_path / "sweeps"), "--data-scale", str(tmp_path / "data_scale"),
                    "--figures", str(tmp_path / "figures"), "--out", str(out)], cwd=ROOT, check=True, timeout=120)
    assert (tmp_path / "figures" / "ablations.png").exists()  # under tmp: the repo's reports are not touched
    for name in ("main.md", "main.tex", "runtime.md", "success_within_k.png"):
        assert (out / name).stat().st_size > 0, name
    text = (out / "summary.json").read_text()
    summary = json.loads(text)
    assert text == json.dumps(summary, indent=1, sort_keys=True) + "\n"
    assert summary["missing"] == ["ours_refine/open_box.json"]
    assert summary["table1"]["avdc"]["all_normalised"] == pytest.approx(1.9)
