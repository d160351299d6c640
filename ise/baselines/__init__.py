"""The policy-learning baselines of Table 1: BC and CQL from d3rlpy on the same trials (paper §5.3).

Each attempt is one decision (a single-step episode): the observation is what the agent has seen, the
action is the task's policy parameter (the guess: a continuous offset or height, or one of two modes)
and the reward is the attempt's success. :mod:`ise.baselines.dataset` turns the experience index and its
embeddings into d3rlpy's ``MDPDataset``; :mod:`ise.baselines.train` fits d3rlpy's ``BC`` / ``CQL``
(``DiscreteBC`` / ``DiscreteCQL`` for the two-mode tasks); :mod:`ise.baselines.policy` loads a trained
policy and runs the evaluation's closed loop with it.

d3rlpy is imported only through :func:`require_d3rlpy`, so ``import ise`` stays cheap and a missing
install stops with the command that fixes it.
"""

from __future__ import annotations

import contextlib
import io
import logging
from typing import Final

log = logging.getLogger(__name__)

LATENT_ALGOS: Final[tuple[str, ...]] = ("pearl_ac", "hipmdp_ac")
"""The latent-context actor-critics (:mod:`ise.baselines.latent`, issue 25): PEARL-AC and HiP-MDP-AC."""
ALGOS: Final[tuple[str, ...]] = ("bc", "cql", *LATENT_ALGOS)
"""Baseline algorithms; each is also an `evaluate` / `report` variant of the same name."""


def train_hint(algo: str, task: str | None = None) -> str:
    """The command that (re)trains ``algo``'s policies: the default pipeline's baselines stage for bc / cql,
    `make latent`'s latent_baselines stage (into data/latent/baselines) for the latent-context ones."""
    where = f" and {task} in baselines.tasks" if task else ""
    if algo in LATENT_ALGOS:
        return (f"run `make latent` (its latent_baselines stage trains into data/latent/baselines) with a variant "
                f"that needs {algo} in latent.variants{where}")
    return f"run `dvc repro baselines` with {algo} in baselines.algos{where}"


D3RLPY_VERSION: Final = "2.8.0"
"""The pinned d3rlpy (pyproject.toml). 2.8.1 requires gymnasium 1.0.0, which metaworld 3.1.1 rejects."""


def require_d3rlpy():
    """Import and return d3rlpy, or stop with the command that installs the pinned version.

    gym 0.26 (a d3rlpy dependency, imported by it for its online-RL helpers, unused here) prints a
    multi-line deprecation notice to stderr on import; it is captured and logged at debug level.
    """
    buf = io.StringIO()
    try:
        with contextlib.redirect_stderr(buf):
            import d3rlpy
    except ImportError as err:
        raise ImportError(
            f"the BC / CQL baselines need d3rlpy=={D3RLPY_VERSION} ({err}): install it with "
            f"`.venv/bin/pip install d3rlpy=={D3RLPY_VERSION}` or re-run `make venv`"
        ) from err
    if buf.getvalue():
        log.debug("import d3rlpy printed: %s", buf.getvalue().strip())
    if d3rlpy.__version__ != D3RLPY_VERSION:
        log.warning("d3rlpy %s is installed, the pipeline is pinned to %s", d3rlpy.__version__, D3RLPY_VERSION)
    return d3rlpy
