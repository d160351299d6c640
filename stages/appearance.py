"""DVC stage `appearance`: retrieval of θ when the object looks like no training object (issue 23).

Usage: python stages/appearance.py --params params.yaml --embeddings data/embeddings \
           --state data/appearance --out reports/appearance

Per task, `appearance.n_trials` fresh scenes, each with a wrong guess executed in the default and in a
randomized object appearance and retrieved against the training videos (`ise/eval/appearance.py`).
Writes `<out>/summary.json` (per task: Random / ISE-Seen / ISE-Unseen error with s.e., the paired
differences) and `<out>/appendix.md`, and logs both to an MLflow run. Every finished scene is appended
to `<state>/<key>/records.jsonl` as it ends, so an interrupted run resumes where it stopped; the key hashes
the settings, the embeddings and the scene code (the import walk of `ise/eval/appearance.py`), so records
of other settings or code are never reused.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import os
import time
from pathlib import Path

from ise.deps import code_sha1
from ise.eval.appearance import ROWS, measure, summarise
from ise.eval.tables import appearance_appendix, appearance_markdown
from ise.jsonl import read_jsonl
from ise.params import load_section
from ise.tracking import log_metrics_flat, start_run, stop_on_sigterm

log = logging.getLogger("appearance")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--embeddings", default="data/embeddings")
    parser.add_argument("--state", default="data/appearance", help="finished scenes (resumption)")
    parser.add_argument("--out", default="reports/appearance")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    stop_on_sigterm()
    p = load_section(args.params, "appearance")
    enc = load_section(args.params, "encode")
    tau = load_section(args.params, "evaluate").tau
    emb_files = {t: Path(args.embeddings) / enc.encoder / f"{t}.npz" for t in p.tasks}
    missing = [str(f) for f in emb_files.values() if not f.exists()]
    if missing:
        raise SystemExit(f"missing embeddings {missing}: run `dvc repro encode` first")
    # a record is reusable only under the same settings, database and scene code (every file a scene executes)
    setting = {"seed_start": p.seed_start, "encoder": enc.encoder, "weights": enc.weights, "tau": tau,
               "emb_sha1": {t: hashlib.sha1(f.read_bytes()).hexdigest() for t, f in emb_files.items()},
               "code_sha1": code_sha1(["ise/eval/appearance.py"])}
    key = hashlib.sha1(json.dumps(setting, sort_keys=True).encode()).hexdigest()[:12]
    state = Path(args.state) / key
    state.mkdir(parents=True, exist_ok=True)
    records_file = state / "records.jsonl"
    done = {(rec["task"], rec["i"]): rec for rec in read_jsonl(records_file)}  # a cut last line: redone
    log.info("params: %s; tau %g, encoder %s; %d scenes kept in %s", p.model_dump(), tau, enc.encoder, len(done), state)
    t0 = time.perf_counter()
    with records_file.open("a") as f:
        def keep(rec: dict) -> None:
            f.write(json.dumps(rec, sort_keys=True, default=str) + "\n")
            f.flush()

        records = measure(list(p.tasks), p.n_trials, p.seed_start, args.embeddings, enc.encoder, enc.weights, tau,
                          p.workers, done=done, on_record=keep)
    seconds = round(time.perf_counter() - t0, 1)
    summary = {"tasks": summarise(records, p.tasks), "tau": tau, "encoder": enc.encoder,
               "seconds_this_run": seconds, "scenes_this_run": len(records) - len(done),  # kept scenes cost nothing here
               "params": p.model_dump()}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps({**summary, "appendix": appearance_appendix(summary)}, indent=1,
                                                 sort_keys=True, default=str) + "\n")
    (out / "appendix.md").write_text(appearance_markdown(summary))
    for task, s in summary["tasks"].items():
        log.info("%s: random %.4f, seen %.4f ± %.4f, unseen %.4f ± %.4f (%d scenes)", task, s["random"]["error"],
                 s["seen"]["error"], s["seen"]["sem"], s["unseen"]["error"], s["unseen"]["sem"], s["seen"]["n"])
    with start_run(p.mlflow_experiment, run_name="appearance: retrieval, seen vs unseen",
                   params={"appearance": p.model_dump(), "tau": tau, "encoder": enc.encoder}):
        log_metrics_flat({t: {row: s[row]["error"] for row in ROWS} for t, s in summary["tasks"].items()})
        import mlflow

        mlflow.log_artifact(str(out / "summary.json"))
        mlflow.log_artifact(str(out / "appendix.md"))
        mlflow.log_artifact(str(records_file))
    print(appearance_markdown(summary), flush=True)
    log.info("wrote %s (%.0f s)", out / "summary.json", seconds)


if __name__ == "__main__":
    main()
