"""The paper's numbers (design §6), as plain data, for the regenerated tables to print beside ours.

Replans until success, 0-based (first-attempt success = 0), M = 14, 400 trials per task. The paper's
suite is not ours, so absolute numbers are not comparable; orderings and ratios between methods are.
Nothing here is computed: every number is copied from the paper.
"""

from __future__ import annotations

from typing import Final

TRIALS_PER_TASK: Final = 400
"""Trials per (method, task) behind Table 1."""

TABLE1: Final[dict[str, dict[str, tuple[float, float]]]] = {
    "CQL": {"push_bar": (9.96, 0.20), "pick_bar": (9.22, 0.19), "slide_brick": (8.94, 0.18),
            "open_box": (3.32, 0.18), "turn_faucet": (5.63, 0.21)},
    "BC": {"push_bar": (10.26, 0.30), "pick_bar": (8.79, 0.32), "slide_brick": (9.24, 0.33),
           "open_box": (1.59, 0.19), "turn_faucet": (3.54, 0.27)},
    "AVDC": {"push_bar": (6.83, 0.27), "pick_bar": (4.41, 0.22), "slide_brick": (7.36, 0.27),
             "open_box": (1.82, 0.16), "turn_faucet": (1.67, 0.16)},
    "Ours (Refine)": {"push_bar": (4.66, 0.23), "pick_bar": (3.87, 0.21), "slide_brick": (6.72, 0.26),
                      "open_box": (1.73, 0.16), "turn_faucet": (1.54, 0.15)},
    "Ours": {"push_bar": (4.26, 0.20), "pick_bar": (3.84, 0.18), "slide_brick": (6.69, 0.26),
             "open_box": (1.25, 0.10), "turn_faucet": (1.39, 0.14)},
}
"""Table 1: method → task → (mean, standard error) of replans until success."""

TABLE1_OVERALL: Final[dict[str, float]] = {"CQL": 2.56, "BC": 1.98, "AVDC": 1.31, "Ours (Refine)": 1.12, "Ours": 1.00}
"""Table 1 "all (normalised)": mean over tasks of method mean / Ours mean."""

TABLE1_METHOD: Final[dict[str, str]] = {"avdc": "AVDC", "ours": "Ours", "ours_refine": "Ours (Refine)",
                                        "bc": "BC", "cql": "CQL"}
"""Our variant → its Table 1 row. ours_no_retrieval, ours_no_rejection and attract have none."""

ATTRACT_VS_REJECT: Final[dict[str, dict[str, float]]] = {
    "attract": {"push_bar": 5.55, "pick_bar": 4.16, "slide_brick": 12.26, "open_box": 1.31, "turn_faucet": 1.31},
    "ours": {"push_bar": 5.95, "pick_bar": 4.35, "slide_brick": 10.60, "open_box": 1.13, "turn_faucet": 1.14},
}
"""Ablation "Attract vs Reject" (means only), keyed by our variant (ours = Reject). Its own runs:
the Reject numbers differ from Table 1's Ours."""

ATTRACT_VS_REJECT_OVERALL: Final[dict[str, float]] = {"attract": 1.07, "ours": 1.00}

SCALING: Final[dict[float, dict[str, float]]] = {
    0.28: {"push_bar": 3.91, "pick_bar": 3.56, "slide_brick": 11.42, "open_box": 1.39, "turn_faucet": 1.59},
    1.00: {"push_bar": 4.26, "pick_bar": 3.84, "slide_brick": 6.69, "open_box": 1.25, "turn_faucet": 1.39},
}
"""Ours with a fraction of the training data (28 % vs 100 %): task → mean replans."""

APPEARANCE: Final[dict[str, dict[str, float]]] = {
    "random": {"push_bar": 0.0954, "pick_bar": 0.0954, "slide_brick": 0.0528, "open_box": 0.4900, "turn_faucet": 0.4900},
    "seen": {"push_bar": 0.0694, "pick_bar": 0.0793, "slide_brick": 0.0448, "open_box": 0.0200, "turn_faucet": 0.0200},
    "unseen": {"push_bar": 0.0693, "pick_bar": 0.0729, "slide_brick": 0.0428, "open_box": 0.0700, "turn_faucet": 0.0200},
}
"""Appendix: raw retrieval error of the hidden parameter, Random / ISE-Seen / ISE-Unseen appearance
(the paper lists them push / box / pick / faucet / brick; no s.e. given)."""

TRIPLE_FAUCET: Final[dict[str, float]] = {"(2, 14)": 0.1859, "(10, 70)": 0.3094, "(40, 280)": 0.5312,
                                          "(120, 840)": 0.6766}
"""Appendix: three faucets in sequence, exact-match rate of the retrieved object's modes (640 trials) per
dataset size (successes, failures)."""

TRIPLE_FAUCET_RANDOM: Final[tuple[float, float]] = (0.1187, 0.0128)
"""Its random retrieval (mean ± s.e., one figure for every size)."""

LATENT_CONTEXT: Final[dict[str, dict[str, float]]] = {
    "HiP-MDP-AC": {"push_bar": 8.65, "pick_bar": 7.65, "slide_brick": 11.29, "open_box": 13.01, "turn_faucet": 13.03},
    "PEARL-AC": {"push_bar": 8.64, "pick_bar": 8.99, "slide_brick": 13.20, "open_box": 13.09, "turn_faucet": 2.57},
    "HiP-MDP-ISE": {"push_bar": 7.88, "pick_bar": 9.62, "slide_brick": 10.35, "open_box": 13.21, "turn_faucet": 13.06},
    "PEARL-ISE": {"push_bar": 5.73, "pick_bar": 5.70, "slide_brick": 7.69, "open_box": 1.60, "turn_faucet": 1.60},
    "Ours": {"push_bar": 4.26, "pick_bar": 3.84, "slide_brick": 6.69, "open_box": 1.25, "turn_faucet": 1.39},
}
"""Appendix: latent-context baselines, replans until success (Table 1's setting; no s.e. given)."""

LATENT_CONTEXT_OVERALL: Final[dict[str, float]] = {"HiP-MDP-AC": 5.10, "PEARL-AC": 3.73, "HiP-MDP-ISE": 5.17,
                                                   "PEARL-ISE": 1.28, "Ours": 1.00}
"""Their overall, normalised to Ours."""

LATENT_CONTEXT_METHOD: Final[dict[str, str]] = {"hipmdp_ac": "HiP-MDP-AC", "pearl_ac": "PEARL-AC",
                                                "hipmdp_ise": "HiP-MDP-ISE", "pearl_ise": "PEARL-ISE", "ours": "Ours"}
"""Our variant → the paper's row."""

NOISY_BACKGROUNDS: Final[dict[str, dict[str, float]]] = {
    "no rejection": {"slide_brick": 6.09, "open_box": 1.91},
    "DINO": {"slide_brick": 5.56, "open_box": 1.65},
    "L2": {"slide_brick": 4.89, "open_box": 1.79},
    "Seg + DINO": {"slide_brick": 5.54, "open_box": 1.65},
    "Seg + L2": {"slide_brick": 4.53, "open_box": 1.65},
}
"""Appendix "noisy environments": replans until success on slide brick and open box with randomly altered
backgrounds, by rejection distance (no s.e. given)."""

NOISY_DISTANCE_ROW: Final[dict[str, str]] = {"none": "no rejection", "l2": "L2", "masked_l2": "Seg + L2",
                                             "dinov2": "DINO", "features": "DINO", "masked_features": "Seg + DINO"}
"""Our rejection distance → the paper's row beside it (`features` / `masked_features`, the encode stage's
offline features, stand in for DINO where no DINOv2 weights are present)."""

DOOR: Final[dict[str, dict[str, float]]] = {
    "ours": {"successes": 15, "n": 20},
    "naive": {"successes": 8, "n": 20},
}
"""§5.6, the real-robot push-or-pull door: single-episode replanning success after an initial failure, ours
against a naive video planner without past information (20 episodes each)."""

DOOR_RANDOM: Final = 0.5
"""§5.6's reference: a perfect random policy that knows the door's two modes."""

RUNTIME_GPU: Final = "RTX 3080 Ti"

RUNTIME: Final[dict[str, dict[str, float]]] = {
    "AVDC": {"sampler": 0.777, "flow": 1.564, "total": 2.341},
    "Ours w/o refine": {"retrieve": 0.487, "sampler": 1.573, "reject": 1.276, "flow": 1.661, "total": 4.997},
    "Ours": {"retrieve+refine": 11.876, "total": 16.466},
}
"""Seconds per replan by component. `total` excludes executing the plan (stated apart: ≈ 25 s)."""

RUNTIME_METHOD: Final[dict[str, str]] = {"avdc": "AVDC", "ours": "Ours w/o refine", "ours_refine": "Ours"}
"""Our variant → its runtime row (the paper's runtime "Ours" is the refining one)."""

EXECUTE_SECONDS: Final = 25.0
"""A failed execution in the paper's simulator, ≈ seconds."""

TIME_TO_SUCCESS: Final[dict[str, dict[str, float]]] = {"AVDC": {"push_bar": 186.5}, "Ours": {"push_bar": 176.8}}
"""Expected time to first success (s), push bar only. They equal replans × (total per replan +
EXECUTE_SECONDS) to rounding: AVDC 6.83 × (2.341 + 25) = 186.7, Ours 4.26 × (16.466 + 25) = 176.6
(Table 1's Ours replans with the refining runtime)."""

TIME_TO_SUCCESS_METHOD: Final[dict[str, str]] = {"avdc": "AVDC", "ours": "Ours"}
"""Our variant → its time-to-success figure."""


def table1_row(variant: str) -> tuple[str, dict[str, tuple[float, float | None]], float] | None:
    """The paper's row to print beside `variant`: (label, task → (mean, sem or None), overall), or None.

    Table 1 where the variant has a row there, else the Attract-vs-Reject ablation for `attract`.
    """
    if variant in TABLE1_METHOD:
        method = TABLE1_METHOD[variant]
        return method, dict(TABLE1[method]), TABLE1_OVERALL[method]
    if variant == "attract":
        means = ATTRACT_VS_REJECT["attract"]
        return "Attract (ablation)", {t: (m, None) for t, m in means.items()}, ATTRACT_VS_REJECT_OVERALL["attract"]
    return None
