"""Sweep helpers: error grids, tolerance bands, and worker-count independence of run_attempts."""

from __future__ import annotations

import pytest

from ise.envs.calibration import Attempt, contiguous_runs, error_grid, eval_hidden, grid, run_attempts, tolerance_from_curve


def test_error_grid_is_symmetric_and_contains_zero():
    g = error_grid(0.05, 4)
    assert 0.0 in g and g[0] == -0.05 and g[-1] == 0.05 and g == sorted(g)
    assert error_grid(0.05, 11) == grid(-0.05, 0.05, 11)


def test_tolerance_band_stops_at_first_failure_on_each_side():
    errors = [-0.2, -0.1, 0.0, 0.1, 0.2, 0.3]
    assert tolerance_from_curve(errors, [1.0, 0.6, 1.0, 0.9, 0.2, 1.0]) == (-0.2, 0.1)
    assert tolerance_from_curve(errors, [1.0, 1.0, 0.4, 1.0, 1.0, 1.0]) == (0.0, 0.0)


def test_contiguous_runs():
    assert contiguous_runs([False, True, True, False, True]) == [(1, 2), (4, 4)]
    assert contiguous_runs([]) == []


def test_eval_hidden_is_seeded_and_in_range():
    assert eval_hidden("push_bar", 5) == eval_hidden("push_bar", 5)
    assert -0.18 <= eval_hidden("push_bar", 6) <= 0.18
    assert eval_hidden("open_box", 7) in ("lift", "slide")


@pytest.mark.sim
def test_results_do_not_depend_on_worker_count():
    attempts = [Attempt("pick_bar", 100 + i, 0.05 * (i - 1), -0.045 + 0.06 * i) for i in range(3)]
    attempts += [Attempt("turn_faucet", 7, "open", "close"), Attempt("turn_faucet", 7, "open", "open")]
    one = run_attempts(attempts, workers=1, progress=False)
    two = run_attempts(attempts, workers=2, progress=False)
    assert one == two
    assert one[-1][0] and not one[-2][0]
