"""DVC stage `report`: regenerate the paper's tables beside ours (design §6, §7).

Usage: python stages/report.py --params params.yaml --eval reports/eval \
           --calibration reports/calibration/summary.json --conditioning reports/conditioning/summary.json \
           --sweeps reports/sweeps --figures reports/figures --out reports/tables

Reads `<eval>/<variant>/<task>.json` for the variants of `report.variants` and writes `<out>/main.md`
and `<out>/main.tex` (Table 1: T, replans until success, success within M, normalised overall, the
paper's rows, the paired difference of the first `report.pairs` with its separation mark, and the
information floor; main.md also every pair's paired differences with a sign test) and prints main.md,
`<out>/runtime.md` (seconds per replan by component, and the time to first success),
`<out>/success_within_k.png` and `<out>/summary.json` (every number the tables show). Missing eval files
leave "–" cells, are listed in the tables and in summary.json, and are logged as warnings. With the
conditioning stage's summary, `<out>/conditioning.md`: do plans depend on the state embedding (executed
success and guess error with the null, own and same-θ embeddings on unseen layouts, beside val/loss gaps).
The sweep stages' points (`--sweeps`, params `sweeps.axes`) give `<out>/ablations.{md,tex,json}` and
`<figures>/ablations.png` (the paper's Figure 5 layout, a DVC plot), logged with the tables to an MLflow
run of experiment `sweeps.mlflow_experiment` (tagged `sweep` = `report`). The data-scale ablation's
results (`--data-scale`, written by `make data-scale`: experiments/data_scale/dvc.yaml) add the sweep
`data_scale` where they exist: read, not a declared dep, so that the default pipeline never runs that
pipeline (`make data-scale` reruns this stage after it). The appendix experiments (`--appearance`, the
`appearance` stage's summary; `--triple-faucet`, the triple-faucet pipeline's, written by `make
triple-faucet`: experiments/triple_faucet/dvc.yaml, read where it exists as the data-scale results are;
`--appearance-replans`, ours and avdc replanning on the unseen appearance, written by `make
appearance-replans`: experiments/appearance/dvc.yaml; `--noisy-backgrounds`, replanning on noisy
backgrounds by rejection distance, written by `make noisy-backgrounds`: experiments/noisy/dvc.yaml; `--door`,
the push-or-pull door's replanning after an initial failure, written by `make door`: experiments/door/dvc.yaml;
`--latent`, the latent-context baselines' records, written by `make latent`: experiments/latent/dvc.yaml;
`--power`, Table 1's pairs at a larger T on fresh seeds, written by `make power`: experiments/power/dvc.yaml;
all read likewise) give `<out>/appendix.md` and `<out>/appendix.json` (keys `latent_context`, `appearance`,
`triple_faucet`, `appearance_replans`, `noisy_backgrounds` with `noisy_backgrounds_claims`, `door` with
`door_claims`, `power`).
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from ise.eval import ablations, figures, report, tables
from ise.constants import ISE_LATENTS, TASKS
from ise.params import load_section
from ise.tracking import ensure_experiment, tracking_uri

log = logging.getLogger("report")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--eval", default="reports/eval")
    parser.add_argument("--calibration", default="reports/calibration/summary.json")
    parser.add_argument("--conditioning", default="reports/conditioning/summary.json",
                        help="the conditioning stage's summary (skipped with a warning where absent)")
    parser.add_argument("--sweeps", default="reports/sweeps", help="the sweep stages' outputs")
    parser.add_argument("--data-scale", default="reports/data_scale",
                        help="the data-scale pipeline's reports (its subset.json and eval/); absent: 'not run'")
    parser.add_argument("--appearance", default="reports/appearance/summary.json",
                        help="the appearance stage's summary (the appendix's table; skipped with a warning where absent)")
    parser.add_argument("--triple-faucet", default="reports/triple_faucet/summary.json",
                        help="the triple-faucet pipeline's summary (`make triple-faucet`; absent: 'not run')")
    parser.add_argument("--appearance-replans", default="reports/appearance_replans/summary.json",
                        help="the unseen-appearance replans' summary (`make appearance-replans`; absent: 'not run')")
    parser.add_argument("--noisy-backgrounds", default="reports/noisy_backgrounds/summary.json",
                        help="the noisy-background replans' summary (`make noisy-backgrounds`; absent: 'not run')")
    parser.add_argument("--door", default="reports/door/summary.json",
                        help="the door's replanning summary (`make door`; absent: 'not run')")
    parser.add_argument("--latent", default="reports/latent/eval",
                        help="the latent-context pipeline's records (`make latent`; absent: from --eval, else 'not run')")
    parser.add_argument("--power", default="reports/power/summary.json",
                        help="the larger-T pairs' summary (`make power`; absent: 'not run')")
    parser.add_argument("--figures", default="reports/figures")
    parser.add_argument("--out", default="reports/tables")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    p = load_section(args.params, "report")
    log.info("params: %s", p.model_dump())

    results, missing = report.load_results(Path(args.eval), p.variants)
    calibration_path = Path(args.calibration)
    calibration = json.loads(calibration_path.read_text()) if calibration_path.exists() else None
    if calibration is None:
        log.warning("%s not found: continuous tasks get no information floor", calibration_path)
    for m in missing:
        log.warning("missing %s", Path(args.eval) / m)
    summary = report.summarise(results, missing, p.variants, p.reference, calibration, pairs=p.pairs)
    for a, b in summary["skipped_pairs"]:
        log.warning("report.pairs: %s − %s skipped (not both in report.variants)", a, b)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "main.md").write_text(tables.main_markdown(summary))
    (out / "main.tex").write_text(tables.main_latex(summary))
    (out / "runtime.md").write_text(tables.runtime_markdown(summary))
    figures.plot_success_within_k(summary, out / "success_within_k.png")
    (out / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    cond_path = Path(args.conditioning)
    if cond_path.exists():
        (out / "conditioning.md").write_text(tables.conditioning_markdown(json.loads(cond_path.read_text())))
    else:
        log.warning("%s not found: no conditioning table (run `dvc repro conditioning`)", cond_path)
    eval_summary = Path(args.eval) / "summary.json"
    check = json.loads(eval_summary.read_text()).get("calibration_check") if eval_summary.exists() else None
    if check:
        with (out / "main.md").open("a") as f:
            f.write("\n" + calibration_note(check) + "\n")

    sweeps = load_section(args.params, "sweeps")
    tasks = sweeps.tasks or load_section(args.params, "evaluate").tasks
    points = ablations.load_points(Path(args.sweeps), sweeps.axes)
    ds = load_section(args.params, "data_scale")
    points["data_scale"] = ablations.load_data_scale(Path(args.eval), Path(args.data_scale), ds.variants, ds.label, tasks)
    abl = ablations.summarise(points, tasks)
    (out / "ablations.md").write_text(ablations.markdown(abl, tasks))
    (out / "ablations.tex").write_text(ablations.latex(abl, tasks))
    (out / "ablations.json").write_text(json.dumps(abl, indent=1, sort_keys=True) + "\n")
    figure = Path(args.figures) / "ablations.png"
    ablations.plot(abl, figure)
    for name, sw in abl.items():
        for label, cell in sw["points"].items():
            if cell["status"] != "ok":
                log.warning("sweep %s point %s: %s", name, label, cell["status"])
    write_appendix(out, Path(args.appearance), Path(args.triple_faucet), Path(args.eval), tasks,
                   Path(args.appearance_replans), Path(args.noisy_backgrounds), Path(args.door), Path(args.latent),
                   Path(args.power))
    _log_run(sweeps.mlflow_experiment, [out / "ablations.md", out / "ablations.json", out / "main.md", figure,
                                        out / "appendix.md", out / "appendix.json"])
    print(tables.main_markdown(summary), flush=True)  # Table 1 with T and the paired differences
    log.info("all (normalised): %s", {v: r["all_normalised"] for v, r in summary["table1"].items()})
    log.info("wrote %s (%d of %d eval files missing)", out, len(missing), len(p.variants) * len(summary["tasks"]))


def calibration_stale(records: Path, eval_dir: Path, variants, tasks) -> list[str]:
    """The ``variant/task`` cells of an appendix pipeline's evaluate-style records (``records/<v>/<t>.json``)
    decoded with another (or an unrecorded) action calibration than the evaluate stage's record of the same
    cell (:func:`ise.eval.ablations.calibration_mismatch`); cells without a record on either side are left out."""
    def stamps(root: Path) -> dict:
        return {f"{v}/{t}": json.loads((root / v / f"{t}.json").read_text()).get("action_calibration_sha1")
                for v in variants for t in tasks if (root / v / f"{t}.json").exists()}

    mine, ref = stamps(records), stamps(eval_dir)
    return list(ablations.calibration_mismatch({c: s for c, s in mine.items() if c in ref}, ref))


def latent_stale(latent: dict[str, dict[str, dict]], ours: dict[str, dict]) -> list[str]:
    """The ``variant/task`` cells of the latent pipeline's records that plan (the -ISE rows) decoded with
    another (or an unrecorded) action calibration than ours' record of the task in the evaluate stage."""
    cells = [(v, t) for v, ts in latent.items() if v in ISE_LATENTS for t in ts if t in ours]
    return list(ablations.calibration_mismatch({f"{v}/{t}": latent[v][t].get("action_calibration_sha1") for v, t in cells},
                                               {f"{v}/{t}": ours[t].get("action_calibration_sha1") for v, t in cells}))


def write_appendix(out: Path, appearance_summary: Path, triple_faucet_summary: Path, eval_dir: Path | None = None,
                   tasks=TASKS, appearance_replans_summary: Path | None = None,
                   noisy_backgrounds_summary: Path | None = None, door_summary: Path | None = None,
                   latent_dir: Path | None = None, power_summary: Path | None = None) -> None:
    """``<out>/appendix.md`` and ``appendix.json``: the appendix experiments whose results exist (the
    latent-context rows from ``latent_dir``, `make latent`'s records, where present, else ``eval_dir``'s)."""
    md, data = ["# Appendix experiments", ""], {}
    if eval_dir is not None:  # the latent-context baselines beside ours: evaluate variants on Table 1's trials
        results, _ = report.load_results(eval_dir, report.LATENT_ROWS, tasks)  # ours (and any the evaluate stage ran)
        stale = []
        if latent_dir is not None and latent_dir.exists():  # read, not a declared dep: `make latent`'s records win
            theirs, _ = report.load_results(latent_dir, report.LATENT_ROWS[:-1], tasks)
            results.update({v: r for v, r in theirs.items() if r})
            stale = latent_stale(theirs, results["ours"])
        data["latent_context"] = {**report.latent_context_summary(results, tasks), "stale": stale}
        md.append(tables.latent_context_markdown(data["latent_context"], tasks))
        if data["latent_context"]["not_run"]:
            md.append(f"Not run: {', '.join(data['latent_context']['not_run'])} (`make latent`: "
                      "experiments/latent/dvc.yaml, after the default pipeline).\n")
        if stale:
            log.warning("latent-context rows %s decoded with another action calibration than ours", ", ".join(stale))
            md.append(f"**Stale**: {', '.join(stale)} were decoded with another action calibration than the evaluate "
                      "stage's ours (ise/action/calibration.json changed since): rerun `make latent`.\n")
    if appearance_summary.exists():
        summary = json.loads(appearance_summary.read_text())
        md.append(tables.appearance_markdown(summary))
        data["appearance"] = tables.appearance_appendix(summary)
    else:
        log.warning("%s not found: no unseen-appearance table (run `dvc repro appearance`)", appearance_summary)
        md.append(f"Unseen appearance: not run ({appearance_summary} absent: `dvc repro appearance`).\n")
    if appearance_replans_summary is not None:  # read, not a declared dep: its pipeline is not the default one
        if appearance_replans_summary.exists():
            summary = json.loads(appearance_replans_summary.read_text())
            md.append(tables.appearance_replans_markdown(summary))
            if eval_dir is not None:
                stale = calibration_stale(appearance_replans_summary.parent / "eval", eval_dir,
                                          summary.get("variants", []), summary.get("tasks", []))
                summary = {**summary, "stale": stale}
                if stale:
                    log.warning("appearance replans: %s decoded with another action calibration", ", ".join(stale))
                    md.append(f"**Stale**: {', '.join(stale)} were decoded with another action calibration than the "
                              "evaluate stage's (ise/action/calibration.json changed since), and the default rows are "
                              "that run's evaluate records, not today's Table 1: rerun `make appearance-replans`.\n")
            data["appearance_replans"] = summary
        else:
            log.warning("%s not found: no unseen-appearance replans (run `make appearance-replans`)",
                        appearance_replans_summary)
            md.append(f"Replanning on an unseen appearance: not run ({appearance_replans_summary} absent: "
                      "`make appearance-replans`).\n")
    if noisy_backgrounds_summary is not None:  # read, not a declared dep: its pipeline is not the default one
        if noisy_backgrounds_summary.exists():
            summary = json.loads(noisy_backgrounds_summary.read_text())
            md.append(tables.noisy_backgrounds_markdown(summary))
            data["noisy_backgrounds"] = summary["table"]  # {distance (and the variants beside) → {task → cell}}
            data["noisy_backgrounds_claims"] = {k: summary[k] for k in ("background", "masking", "minus_none",
                                                                        "not_run", "paper")}
        else:
            log.warning("%s not found: no noisy-background table (run `make noisy-backgrounds`)",
                        noisy_backgrounds_summary)
            md.append(f"Replanning on noisy backgrounds: not run ({noisy_backgrounds_summary} absent: "
                      "`make noisy-backgrounds`).\n")
    if door_summary is not None:  # read, not a declared dep: its pipeline is not the default one
        if door_summary.exists():
            summary = json.loads(door_summary.read_text())
            md.append(tables.door_markdown(summary))
            data["door"] = summary["methods"]  # {method → {success, sem, n}}
            data["door_claims"] = {k: v for k, v in summary.items() if k != "methods"}
        else:
            log.warning("%s not found: no door table (run `make door`)", door_summary)
            md.append(f"The push-or-pull door: not run ({door_summary} absent: `make door`).\n")
    if power_summary is not None:  # read, not a declared dep: its pipeline is not the default one
        if power_summary.exists():
            summary = json.loads(power_summary.read_text())
            md.append(tables.power_markdown(summary))
            stale = [] if eval_dir is None else calibration_stale(power_summary.parent / "eval", eval_dir,
                                                                  summary["variants"], summary["tasks"])
            if stale:
                log.warning("power: %s decoded with another action calibration", ", ".join(stale))
                md.append(f"**Stale**: {', '.join(stale)} were decoded with another action calibration than the "
                          "evaluate stage's (ise/action/calibration.json changed since): rerun `make power`.\n")
            data["power"] = {**summary, "stale": stale}
        else:
            log.warning("%s not found: no larger-T pairs (run `make power`)", power_summary)
            md.append(f"Table 1's pairs at a larger T: not run ({power_summary} absent: `make power`).\n")
    if triple_faucet_summary.exists():  # read, not a declared dep: its pipeline is not the default one
        summary = json.loads(triple_faucet_summary.read_text())
        md.append(tables.triple_faucet_markdown(summary))
        data["triple_faucet"] = tables.triple_faucet_appendix(summary)
    else:
        log.warning("%s not found: no triple-faucet table (run `make triple-faucet`)", triple_faucet_summary)
        md.append(f"Three faucets in sequence: not run ({triple_faucet_summary} absent: `make triple-faucet`).\n")
    (out / "appendix.md").write_text("\n".join(md))
    (out / "appendix.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


def calibration_note(check: dict[str, str]) -> str:
    """Table 1's line on the action calibration: fitted on this collection's videos, or not (and the fix)."""
    bad = {t: v for t, v in check.items() if v != "ok"}
    if not bad:
        return (f"Action calibration (`ise/action/calibration.json`): fitted on this collection's videos "
                f"(all {len(check)} tasks: the same keys, guesses and outcomes).")
    return ("**Action calibration not fitted on this collection** (" + "; ".join(f"{t}: {v}" for t, v in bad.items())
            + "): refit with `python benchmarks/action.py --fit`.")


def _log_run(experiment: str, files: list[Path]) -> None:
    """The report's MLflow run: the ablation tables and figure as artifacts."""
    from mlflow.tracking import MlflowClient

    uri = tracking_uri()
    client = MlflowClient(tracking_uri=uri)
    run = client.create_run(ensure_experiment(experiment, uri), run_name="report: ablation tables and figure",
                            tags={"sweep": "report"})
    for f in files:
        if f.exists():
            client.log_artifact(run.info.run_id, str(f))
    client.set_terminated(run.info.run_id)


if __name__ == "__main__":
    main()
