"""Slide brick's push-height table: the correct guess as a function of the ramp friction θ.

The right height depends on friction through the physics of the slide back (stop distance
d = g·Δh / a with a = g(θ cos α − sin α)), the brick's overshoot after the hand retreats and the
controller's timing, so it is measured rather than derived: a friction × height sweep of the scripted
policy (the reference code did the same by grid search, design §A3). For every friction of the
sweep the success band of heights is found (the longest run of heights that succeed on at least 3 of 4
seeds); its centre is the correct guess there, and :func:`push_height` interpolates linearly
between frictions (:mod:`ise.envs.brick_heights` reads the committed table).

Regenerate the committed table (about 5 minutes on 2 cores)::

    python -m ise.envs.brick_table --write
"""

from __future__ import annotations

import argparse
import json
import logging

import numpy as np

from ise.envs.brick_heights import TABLE_PATH, push_height
from ise.envs.calibration import Attempt, contiguous_runs, grid, run_attempts
from ise.envs.spec import get_spec

log = logging.getLogger(__name__)

SWEEP_SEED0 = 500_000  # sweep seeds, disjoint from collection and evaluation seeds
HEIGHT_RANGE = (0.125, 0.197)  # push heights swept (m); below, the brick never reaches the wood


def sweep(
    frictions: list[float],
    heights: list[float],
    n_seeds: int,
    workers: int = 1,
    seed0: int = SWEEP_SEED0,
    threshold: float = 0.75,
) -> dict:
    """Success rate for every (friction, height) over ``n_seeds`` seeds, and each friction's band.

    A height belongs to the band when at least ``threshold`` of the seeds succeed there; the band is
    the longest run of such heights. Returns a JSON-ready dict: ``frictions``, ``heights``, ``success``
    (len(frictions) × len(heights) rates), and per friction ``bands`` ([lo, hi], or None) and ``centres``.
    """
    attempts = [
        Attempt("slide_brick", seed0 + s, mu, h) for mu in frictions for h in heights for s in range(n_seeds)
    ]
    results = run_attempts(attempts, workers=workers, desc="brick friction x height")
    ok = np.array([r[0] for r in results], dtype=float).reshape(len(frictions), len(heights), n_seeds)
    rate = ok.mean(axis=2)
    bands, centres = [], []
    for row in rate:
        runs = contiguous_runs(row >= threshold - 1e-9)
        if not runs:
            bands.append(None)
            centres.append(None)
            continue
        lo, hi = max(runs, key=lambda r: (r[1] - r[0], -r[0]))
        bands.append([heights[lo], heights[hi]])
        centres.append(round(0.5 * (heights[lo] + heights[hi]), 6))
    return {
        "frictions": list(frictions),
        "heights": list(heights),
        "n_seeds": n_seeds,
        "threshold": threshold,
        "success": rate.round(4).tolist(),
        "bands": bands,
        "centres": centres,
    }


def check_table(n_frictions: int, n_heights: int, workers: int) -> dict:
    """Re-measure a coarse friction × height grid and check the committed table against it.

    Frictions are spread over the evaluation range (not the table's grid), so this also checks the
    interpolation between the table's frictions.
    """
    spec = get_spec("slide_brick")
    frictions = grid(spec.eval_low, spec.eval_high, n_frictions)
    heights = grid(*HEIGHT_RANGE, n_heights)
    result = sweep(frictions, heights, n_seeds=1, workers=workers, seed0=SWEEP_SEED0 + 10_000)
    table = [push_height(mu) for mu in frictions]
    inside = [band is not None and band[0] - 1e-9 <= h <= band[1] + 1e-9 for h, band in zip(table, result["bands"])]
    result.update(table_heights=[round(h, 6) for h in table], table_in_band=float(sum(inside) / len(inside)))
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true", help=f"write {TABLE_PATH.name}")
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--step", type=float, default=0.001, help="height step (m)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    spec = get_spec("slide_brick")
    lo, hi = HEIGHT_RANGE
    heights = grid(lo, hi, int(round((hi - lo) / args.step)) + 1)
    result = sweep(list(spec.train_grid), heights, args.seeds, args.workers)
    missing = [mu for mu, c in zip(result["frictions"], result["centres"]) if c is None]
    if missing:
        raise SystemExit(f"no push height succeeds for frictions {missing}: the suite needs recalibration")
    for mu, band in zip(result["frictions"], result["bands"]):
        log.info("friction %.2f: success band %.3f..%.3f", mu, *band)
    if args.write:
        TABLE_PATH.write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
        log.info("wrote %s", TABLE_PATH)


if __name__ == "__main__":
    main()
