"""Slide brick's push-height table: the correct guess as a function of the ramp friction θ.

The right height depends on friction through the physics of the slide back (stop distance
d = g·Δh / a with a = g(θ cos α − sin α)), the brick's overshoot after the hand retreats and the
controller's timing, so it is measured rather than derived: a friction × height sweep of the scripted
policy (the reference code did the same by grid search, REFERENCE A§3). For every friction of the
sweep the success band of heights is found (the longest run of heights that succeed on at least 3 of 4
seeds); its centre is the correct guess there, and :func:`push_height` interpolates linearly
between frictions.

Regenerate the committed table (about 5 minutes on 2 cores)::

    python -m ise.envs.brick_table --write
"""

from __future__ import annotations

import argparse
import functools
import json
import logging
from pathlib import Path

import numpy as np

from ise.envs.calibration import Attempt, contiguous_runs, grid, run_attempts
from ise.envs.spec import get_spec

log = logging.getLogger(__name__)

TABLE_PATH = Path(__file__).with_name("brick_heights.json")
SWEEP_SEED0 = 500_000  # sweep seeds, disjoint from collection and evaluation seeds
HEIGHT_RANGE = (0.125, 0.197)  # push heights swept (m); below, the brick never reaches the wood


@functools.cache
def _table() -> tuple[np.ndarray, np.ndarray]:
    if not TABLE_PATH.exists():
        raise FileNotFoundError(
            f"{TABLE_PATH} is missing: regenerate it with `python -m ise.envs.brick_table --write`"
        )
    data = json.loads(TABLE_PATH.read_text())
    return np.asarray(data["frictions"], float), np.asarray(data["centres"], float)


def push_height(friction: float) -> float:
    """Correct push height (m of brick-centre height at which the hand retreats) for a friction."""
    frictions, centres = _table()
    return float(np.interp(float(friction), frictions, centres))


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
