"""Static facts about the five tasks: hidden-parameter grids, ranges and guesses (design §3).

This module imports no simulator, so ``import ise.envs`` stays cheap. Everything that touches MuJoCo
or Meta-World lives in the task modules beside it.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from ise.constants import EXTRA_TASKS, TASKS

Kind = Literal["continuous", "discrete"]


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    """What the rest of the pipeline may know about a task without building it.

    Attributes:
        name: task name, one of ``ise.constants.TASKS``.
        kind: ``continuous`` (θ and the guess are floats) or ``discrete`` (θ and the guess are mode names).
        train_grid: the θ values objects are collected on.
        eval_low, eval_high: evaluation θ ~ U(eval_low, eval_high) (continuous tasks).
        modes: the θ values of a discrete task (evaluation draws one uniformly).
        guess_low, guess_high: the range a continuous guess may take (the policy clips to it).
        guess_unit: what the guess means, for plots and logs.
    """

    name: str
    kind: Kind
    train_grid: tuple
    eval_low: float = 0.0
    eval_high: float = 0.0
    modes: tuple[str, ...] = ()
    guess_low: float = 0.0
    guess_high: float = 0.0
    guess_unit: str = ""

    @property
    def continuous(self) -> bool:
        return self.kind == "continuous"

    def check_hidden(self, theta, *, grid_ok: bool = True) -> float | str:
        """Return θ normalised (float or mode name), or raise ValueError saying what is allowed."""
        if self.continuous:
            try:
                value = float(theta)
            except (TypeError, ValueError):
                raise ValueError(
                    f"hidden parameter for task '{self.name}' must be a number in "
                    f"[{self.eval_low}, {self.eval_high}], got {theta!r}"
                ) from None
            lo, hi = min(self.eval_low, min(self.train_grid)), max(self.eval_high, max(self.train_grid))
            if not (lo - 1e-9 <= value <= hi + 1e-9) or not np.isfinite(value):
                raise ValueError(
                    f"hidden parameter {value!r} is outside the range of task '{self.name}': "
                    f"allowed [{lo}, {hi}]"
                )
            return value
        if theta not in self.modes:
            raise ValueError(
                f"hidden parameter {theta!r} is not a mode of task '{self.name}': allowed {list(self.modes)}"
            )
        return str(theta)

    def check_guess(self, guess) -> float | str:
        """Return the guess normalised, or raise ValueError saying what is allowed."""
        if self.continuous:
            try:
                value = float(guess)
            except (TypeError, ValueError):
                raise ValueError(
                    f"guess for task '{self.name}' must be a number ({self.guess_unit}), got {guess!r}"
                ) from None
            if not np.isfinite(value):
                raise ValueError(f"guess for task '{self.name}' must be finite, got {guess!r}")
            return value
        if guess not in self.modes:
            raise ValueError(f"guess {guess!r} is not a mode of task '{self.name}': allowed {list(self.modes)}")
        return str(guess)

    def sample_eval(self, rng: np.random.Generator) -> float | str:
        """Draw θ from the evaluation distribution."""
        if self.continuous:
            return float(rng.uniform(self.eval_low, self.eval_high))
        return str(self.modes[int(rng.integers(len(self.modes)))])


COM_SCALE = -0.9
"""Bars: the hidden COM sits at ``COM_SCALE · θ`` from the rod's visible centre (design §A1.1)."""


def _grid(lo: float, hi: float, step: float) -> tuple[float, ...]:
    n = int(round((hi - lo) / step)) + 1
    return tuple(round(lo + i * step, 6) for i in range(n))


COM_GRID = _grid(-0.18, 0.18, 0.015)  # 25 values (design §3)
FRICTION_GRID = _grid(0.24, 0.40, 0.01)  # 17 values

SPECS: dict[str, TaskSpec] = {
    "push_bar": TaskSpec(
        "push_bar", "continuous", COM_GRID, -0.18, 0.18,
        guess_low=-0.19, guess_high=0.19, guess_unit="contact x offset from the bar's visible centre (m)",
    ),
    "pick_bar": TaskSpec(
        "pick_bar", "continuous", COM_GRID, -0.18, 0.18,
        guess_low=-0.19, guess_high=0.19, guess_unit="grasp x offset from the bar's visible centre (m)",
    ),
    "slide_brick": TaskSpec(
        "slide_brick", "continuous", FRICTION_GRID, 0.24, 0.40,
        guess_low=0.09, guess_high=0.197, guess_unit="brick height at which the hand retreats (m)",
    ),
    "open_box": TaskSpec("open_box", "discrete", ("lift", "slide"), modes=("lift", "slide")),
    "turn_faucet": TaskSpec("turn_faucet", "discrete", ("open", "close"), modes=("open", "close")),
}
FAUCETS_MODES = tuple(a + b + c for a in "oc" for b in "oc" for c in "oc")
"""turn_faucets: one letter per faucet, left to right, ``o`` open (CCW) or ``c`` close (CW)."""
SPECS["turn_faucets"] = TaskSpec("turn_faucets", "discrete", FAUCETS_MODES, modes=FAUCETS_MODES)
SPECS["open_door"] = TaskSpec("open_door", "discrete", ("push", "pull"), modes=("push", "pull"))
"""open_door: the way the door opens, away from the robot (``push``) or towards it (``pull``)."""
assert tuple(SPECS)[: len(TASKS)] == TASKS and tuple(SPECS)[len(TASKS):] == EXTRA_TASKS


def get_spec(task: str) -> TaskSpec:
    """Look a task up by name, with an error that lists the valid names."""
    try:
        return SPECS[task]
    except KeyError:
        raise ValueError(f"unknown task {task!r}: choose one of {list(SPECS)}") from None
