"""How well failed interactions place θ: one failure by feature choice, and several combined.

Usage: python benchmarks/retrieval_evidence.py [--embeddings data/embeddings/pixels] [--params params.yaml]
           [--tasks push_bar pick_bar slide_brick] [--trials data/eval/<setting hash>]
           [--out reports/bench/retrieval_evidence.json]

Reads the encode stage's per-episode features (`data/embeddings/<encoder>/<task>.npz`); the queries are
the held-out objects' failures (splits val and test), the database every training video, as the
Retrieval Module's. Per continuous task it prints and writes:

- ``nearest``: the mean |θ of the nearest training entry − true θ| of one failure, for the stage's PCA
  features and for alternatives built from the same raw features (the raw vector, PCA-k of it, the
  frames minus the first frame), and for the stage's features with a share of the training failures
  kept (every success kept; 5 random draws each): is it the features or the data that limit it?
- ``combined``: after the first k failures of each held-out object (k = 1 … its number of failures),
  the expected |θ − true θ| under p (the Retrieval Module's τ) and the mass within half a grid step,
  for the paper's query (the latest failure: ``latest``) and for every failure so far
  (``posterior``: :func:`ise.planning.retrieval.posterior_probs`, variant ``ours_posterior``).
- ``trials`` (with ``--trials``, an evaluate stage's finished trials): per retrieving variant, over its
  attempts after the first, |retrieved θ − true θ| of the candidate it executed and of the best of its
  candidates (median, and the share within half a grid step).
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ise.data.embeddings import load_embeddings  # noqa: E402
from ise.distances import distances, retrieval_probs  # noqa: E402
from ise.envs.spec import get_spec  # noqa: E402
from ise.params import load_section  # noqa: E402
from ise.planning.retrieval import posterior_probs  # noqa: E402

N_FRAMES = 8  # frames per video feature (encode.n_frames): the raw vector is their features concatenated


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12)


def _pca(x: np.ndarray, fit: np.ndarray, k: int) -> np.ndarray:
    mean = x[fit].mean(axis=0)
    _, _, vt = np.linalg.svd(x[fit] - mean, full_matrices=False)
    return (x - mean) @ vt[:k].T


def _nearest_error(feat: np.ndarray, hidden: np.ndarray, query: np.ndarray, database: np.ndarray) -> float:
    d = distances(feat[query], feat[database], "l2")
    return float(np.abs(hidden[database][d.argmin(axis=1)] - hidden[query]).mean())


def task_evidence(emb: dict, tau: float, half_step: float) -> dict:
    hidden = np.asarray(emb["hidden"]).astype(float)
    train = np.asarray(emb["split"]) == "train"
    success = np.asarray(emb["success"]).astype(bool)
    query = ~train & ~success
    raw = np.asarray(emb["raw"], np.float64)
    frames = raw.reshape(len(raw), N_FRAMES, -1)
    motion = (frames[:, 1:] - frames[:, :1]).reshape(len(raw), -1)
    features = {"stage pca": np.asarray(emb["pca"], np.float64), "raw": _unit(raw), "motion (frames - first)": _unit(motion)}
    features.update({f"pca-{k} of raw": _unit(_pca(raw, train, k)) for k in (8, 16, 64, 128)})
    nearest = {name: _nearest_error(f, hidden, query, train) for name, f in features.items()}
    rng = np.random.default_rng(0)
    kept = {}
    for share in (0.25, 0.5, 1.0):
        errs = [_nearest_error(features["stage pca"], hidden, query, train & (success | (rng.random(len(raw)) < share)))
                for _ in range(5 if share < 1 else 1)]
        kept[str(share)] = float(np.mean(errs))

    database, labels = features["stage pca"][train], hidden[train]
    grid, label_text = np.unique(labels), labels.astype(str)
    combined: dict = {}
    objects = np.asarray(emb["object_id"])
    for obj in np.unique(objects[query]):
        rows = np.nonzero(query & (objects == obj))[0]
        queries = features["stage pca"][rows]
        logits = -distances(queries, database, "l2") / tau
        err = np.abs(grid - hidden[rows[0]])
        for k in range(1, len(rows) + 1):
            for name, p in (("latest", retrieval_probs(queries[k - 1:k], database, tau, "l2")[0]),
                            ("posterior", posterior_probs(logits[:k], label_text))):
                per_theta = np.array([p[labels == g].sum() for g in grid])
                cell = combined.setdefault(name, {}).setdefault(str(k), {"expected_error": [], "mass_within_half_step": []})
                cell["expected_error"].append(float(per_theta @ err))
                cell["mass_within_half_step"].append(float(per_theta[err <= half_step + 1e-9].sum()))
    for cells in combined.values():
        for k, cell in cells.items():
            cells[k] = {"n_objects": len(cell["expected_error"]), **{m: float(np.mean(v)) for m, v in cell.items()}}
    return {"n_queries": int(query.sum()), "n_database": int(train.sum()), "random_error": float(
        np.abs(hidden[train][None] - hidden[query][:, None]).mean()), "nearest": nearest,
        "nearest_with_share_of_failures": kept, "combined": combined, "tau": tau, "half_grid_step": half_step}


def trial_retrievals(trials: Path, task: str, half_step: float) -> dict:
    """Per variant whose attempts record ``retrieved_hidden``: the executed and the best candidate's θ error."""
    out = {}
    for path in sorted(trials.glob(f"*/{task}.jsonl")):
        picked, best = [], []
        for line in path.read_text().splitlines():
            trial = json.loads(line)
            for a in trial["attempts"]:
                if "retrieved_hidden" in a:
                    err = np.abs(np.asarray(a["retrieved_hidden"], float) - float(trial["hidden"]))
                    picked.append(err[a["picked"]])
                    best.append(err.min())
        if picked:
            picked, best = np.asarray(picked), np.asarray(best)
            out[path.parent.name] = {"n_attempts": len(picked), "picked_median": float(np.median(picked)),
                                     "picked_within_half_step": float(np.mean(picked <= half_step + 1e-9)),
                                     "best_median": float(np.median(best)),
                                     "best_within_half_step": float(np.mean(best <= half_step + 1e-9))}
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--embeddings", type=Path, default=ROOT / "data/embeddings/pixels")
    parser.add_argument("--params", default=str(ROOT / "params.yaml"))
    parser.add_argument("--tasks", nargs="+", default=["push_bar", "pick_bar", "slide_brick"])
    parser.add_argument("--trials", type=Path, default=None, help="an evaluate setting's trials (data/eval/<hash>)")
    parser.add_argument("--out", type=Path, default=ROOT / "reports/bench/retrieval_evidence.json")
    args = parser.parse_args(argv)
    tau = load_section(args.params, "evaluate").tau
    out = {"date": datetime.date.today().isoformat(), "embeddings": str(args.embeddings), "tasks": {}}
    for task in args.tasks:
        path = args.embeddings / f"{task}.npz"
        if not path.exists():
            raise SystemExit(f"{path} is missing: run `dvc repro encode` first")
        grid = np.asarray(get_spec(task).train_grid, float)
        res = task_evidence(load_embeddings(path), tau, float(np.diff(grid).min()) / 2)
        out["tasks"][task] = res
        print(f"{task}: one failure, nearest entry's θ error (random {res['random_error']:.3f}): "
              + ", ".join(f"{k} {v:.3f}" for k, v in res["nearest"].items()))
        print("  with a share of the training failures: "
              + ", ".join(f"{k} {v:.3f}" for k, v in res["nearest_with_share_of_failures"].items()))
        for name, cells in res["combined"].items():
            print(f"  {name}: expected θ error after k failures (τ {tau}): "
                  + ", ".join(f"k={k} {c['expected_error']:.3f} (within ½ step {c['mass_within_half_step']:.2f}, "
                              f"n {c['n_objects']})" for k, c in cells.items()))
        if args.trials is not None:
            res["trials"] = trial_retrievals(args.trials, task, res["half_grid_step"])
            out["trials"] = str(args.trials)
            for name, r in res["trials"].items():
                print(f"  {name} in {args.trials.name}: retrieved θ error of the executed candidate median "
                      f"{r['picked_median']:.3f} (within ½ step {r['picked_within_half_step']:.2f}), of the best "
                      f"{r['best_median']:.3f} ({r['best_within_half_step']:.2f}); {r['n_attempts']} attempts")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
