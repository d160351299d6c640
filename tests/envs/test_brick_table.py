"""The committed slide-brick push-height table (measured by `python -m ise.envs.brick_table --write`)."""

from __future__ import annotations

import json

import numpy as np

from ise.envs import oracle_guess
from ise.envs.brick_table import TABLE_PATH, push_height
from ise.envs.spec import get_spec


def test_table_covers_the_training_grid_and_is_consistent():
    data = json.loads(TABLE_PATH.read_text())
    spec = get_spec("slide_brick")
    assert data["frictions"] == list(spec.train_grid)
    for mu, band, centre in zip(data["frictions"], data["bands"], data["centres"]):
        assert band is not None, f"no push height succeeded at friction {mu}"
        assert band[0] <= centre <= band[1]
        assert spec.guess_low <= centre <= spec.guess_high


def test_push_height_rises_with_friction():
    """Physics: more friction brakes harder, so the brick must start higher to reach the band."""
    mus = np.linspace(0.24, 0.40, 9)
    heights = np.array([push_height(m) for m in mus])
    assert heights[-1] - heights[0] > 0.02, "the correct height barely depends on friction"
    assert np.all(np.diff(heights) > -0.003), "push height is far from monotone in friction"


def test_oracle_interpolates_between_grid_points():
    data = json.loads(TABLE_PATH.read_text())
    f, c = data["frictions"], data["centres"]
    mid = 0.5 * (f[3] + f[4])
    assert abs(oracle_guess("slide_brick", mid) - 0.5 * (c[3] + c[4])) < 1e-9
