"""The push-or-pull door's replanning table (issue 24 part 2; the paper's §5.6, simulated).

The `door_eval` stage runs Table 1's trial loop on `open_door` with the door's joint model at
M = 2: attempt 0 is the shared null-embedding plan, and the scenes whose attempt 0 failed are the
"initial failures" of the paper's protocol. On those, attempt 1 is the single replanning episode: ours
(retrieval from the failed interaction, n candidates, rejection) against the naive planner, which plans
again without past information (``avdc``: the null embedding, one candidate). Both methods replan on
the same scenes (attempt 0 is one computation for both), so their success rates pair scene by scene.
"""

from __future__ import annotations

import numpy as np

from ise.eval.metrics import paired_difference
from ise.eval.paper import DOOR, DOOR_RANDOM
from ise.stats import mean_sem

METHODS: dict[str, str] = {"ours": "ours", "naive": "avdc"}
"""The table's methods → the evaluate variant that runs each."""


def initial_failures(summary: dict) -> list[int]:
    """Positions (trial order) of the trials whose attempt 0 failed, from an ``evaluate`` summary at M = 2."""
    if summary["max_attempts"] != 2:
        raise ValueError(f"the door's table reads single replanning episodes: it needs max_attempts 2, "
                         f"got {summary['max_attempts']}")
    return [i for i, r in enumerate(summary["replans"]) if r == 1]


def door_summary(summaries: dict[str, dict], first_frame_noise: float) -> dict:
    """``summaries``: evaluate variant → its open_door summary (``reports/door/eval/<variant>/open_door.json``);
    ``first_frame_noise``: the σ they planned with (recorded beside the table).

    Returns the appendix entry: per method the success of its replanning attempt over the initial
    failures (``success``, ``sem``, ``n``), ``ours_minus_naive`` (paired over those scenes, 2 s.e.),
    the first attempt's success (shared), the paper's rows and its random-policy reference."""
    seeds = {v: summaries[v]["seeds"] for v in METHODS.values()}
    if seeds["ours"] != seeds["avdc"]:
        raise ValueError("ours and avdc ran different door scenes: rerun the door_eval stage")
    failed = initial_failures(summaries["ours"])
    if failed != initial_failures(summaries["avdc"]):
        raise ValueError("ours and avdc disagree on which door scenes failed at attempt 0, which they share: "
                         "their trials come from different settings (rerun the door_eval stage)")
    out: dict = {}
    wins = {}
    for method, v in METHODS.items():
        solved = np.asarray(summaries[v]["solved"], dtype=float)[failed]
        wins[method] = solved
        m, e = mean_sem(solved) if len(solved) else (float("nan"), float("nan"))
        out[method] = {"success": m, "sem": e, "n": int(len(solved))}
    first = np.array([r == 0 for r in summaries["ours"]["replans"]], dtype=float)
    m, e = mean_sem(first)
    table = {"methods": out, "first_attempt": {"success": m, "sem": e, "n": int(len(first))},
             "n_scenes": int(len(first)), "n_initial_failures": int(len(failed)),
             "n_candidates": int(summaries["ours"]["n_candidates"]), "first_frame_noise": first_frame_noise,
             "paper": {k: {"success": r["successes"] / r["n"], "n": r["n"]} for k, r in DOOR.items()},
             "random_reference": DOOR_RANDOM}
    if len(failed):
        # ours − naive on success (1 / 0 per scene): paired_difference's "replans" a − b, here on successes
        table["ours_minus_naive"] = paired_difference(wins["ours"], wins["naive"])
    return table
