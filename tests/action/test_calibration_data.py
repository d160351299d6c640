"""The committed action calibration records the videos it was fitted on, and a collection can be checked
against them (`ise.action.check_fitted_data`; the evaluate stage reports it), and `benchmarks/action.py --fit`
refits each task at the resolution the file records."""

from __future__ import annotations

import json

import pandas as pd

from ise.action import CALIBRATION_PATH, check_fitted_data, load_calibration
from ise.action.calibration import fitted_data
from ise.constants import TASKS


def _index() -> pd.DataFrame:
    return pd.DataFrame({"task": ["push_bar"] * 3, "key": ["push_bar_00000_00", "push_bar_00000_01", "push_bar_00001_00"],
                         "guess_value": [0.108, -0.0675, 0.0135], "success": [False, False, True],
                         "split": ["train"] * 3})


def _calibration(tmp_path, index) -> str:
    path = tmp_path / "calibration.json"
    path.write_text(json.dumps({"tasks": {"push_bar": {"coef": [1.0]}},
                                "fitted_on_data": {"push_bar": fitted_data(index)}}))
    return str(path)


def test_the_check_passes_on_the_data_it_was_fitted_on_and_names_what_differs(tmp_path):
    index = _index()
    path = _calibration(tmp_path, index)
    assert check_fitted_data(index, path) == {"push_bar": None}
    # more videos in the collection (other tasks, other splits) do not matter
    more = pd.concat([index, index.assign(task="pick_bar", key=index["key"].str.replace("push", "pick"))])
    assert check_fitted_data(more, path) == {"push_bar": None}
    changed = index.copy()
    changed.loc[1, "guess_value"] = -0.081  # re-collected with another guess grid
    assert "other guesses or outcomes" in check_fitted_data(changed, path)["push_bar"]
    flipped = index.copy()
    flipped.loc[2, "success"] = False
    assert "other guesses or outcomes" in check_fitted_data(flipped, path)["push_bar"]
    missing = check_fitted_data(index.iloc[:2], path)["push_bar"]
    assert "1 of the 3 videos" in missing and "push_bar_00001_00" in missing
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps({"tasks": {"push_bar": {}}}))
    assert "benchmarks/action.py --fit" in check_fitted_data(index, bare)["push_bar"]


def test_the_committed_calibration_records_its_fit_data_for_every_task():
    data = json.loads(CALIBRATION_PATH.read_text())["fitted_on_data"]
    assert set(data) == set(load_calibration()) == set(TASKS)
    for task, rec in data.items():
        assert rec["n_videos"] == len(rec["keys"]) > 0 and all(k.startswith(task) for k in rec["keys"]), task


def test_a_plain_refit_fits_each_task_at_the_resolution_its_calibration_records(load_script):
    fit_resolutions = load_script("benchmarks/action.py").fit_resolutions
    recorded = {"slide_brick": "degraded to 32²", "push_bar": "native"}
    assert fit_resolutions(["slide_brick", "push_bar", "open_box"], recorded, None) == \
        {"slide_brick": "degraded", "push_bar": "native", "open_box": "native"}
    assert fit_resolutions(["slide_brick", "open_box"], recorded, "native") == {"slide_brick": "native", "open_box": "native"}
    # the committed file: slide brick's constants from degraded frames (docs/results.md), the others native
    committed = json.loads(CALIBRATION_PATH.read_text()).get("fit_resolution", {})
    assert fit_resolutions(TASKS, committed, None) == {t: "degraded" if t == "slide_brick" else "native" for t in TASKS}
