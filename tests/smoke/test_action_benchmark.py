"""Smoke test: benchmarks/action.py on a tiny collected dataset, as a subprocess: it measures, `--fit`
refits the calibration of the measured task only, and a rerun with that calibration decodes the same."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from ise.action import CALIBRATION_PATH

ROOT = Path(__file__).resolve().parents[2]
TASK = "open_box"

pytestmark = [pytest.mark.slow, pytest.mark.sim]


def _run(args, tmp_path):
    env = {**os.environ, "MUJOCO_GL": "egl", "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path}/mlflow.db"}
    subprocess.run([sys.executable, *args], cwd=ROOT, env=env, check=True, timeout=900)


def test_action_benchmark_measures_and_refits_one_task(tmp_path):
    params = yaml.safe_load((ROOT / "tests" / "params_smoke.yaml").read_text())
    params["collect"]["tasks"] = [TASK]
    params["action_bench"]["tasks"] = [TASK]
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    raw = tmp_path / "raw"
    _run(["stages/collect.py", "--params", str(tmp_path / "params.yaml"), "--out", str(raw),
          "--report", str(tmp_path / "collect.json")], tmp_path)

    calib = tmp_path / "calibration.json"
    shutil.copy(CALIBRATION_PATH, calib)
    bench = ["benchmarks/action.py", "--params", str(tmp_path / "params.yaml"), "--raw", str(raw),
             "--calibration", str(calib)]
    _run([*bench, "--fit", "--out", str(tmp_path / "fit.json")], tmp_path)
    report = json.loads((tmp_path / "fit.json").read_text())
    assert set(report) == {TASK}
    r = report[TASK]
    assert r["n_train_videos"] > 0 and r["seconds_per_decode"]["mean"] > 0
    for res in ("native", "degraded"):
        for group in ("heldout", "all"):
            block = r[res][group]
            assert block["n_videos"] > 0 and 0.0 <= block["videos"]["exact_match"] <= 1.0
    old, new = json.loads(CALIBRATION_PATH.read_text()), json.loads(calib.read_text())
    assert {t: c for t, c in new["tasks"].items() if t != TASK} == {t: c for t, c in old["tasks"].items() if t != TASK}
    assert 0 < new["tasks"][TASK]["n_train"] <= r["n_train_videos"]  # fitted on the train videos
    assert new["params"]["n_points"] == params["action"]["n_points"]
    assert new["fit_resolution"][TASK] == "native" and r["fit_on"] == "native"  # per task: the others keep theirs

    _run([*bench, "--out", str(tmp_path / "again.json")], tmp_path)  # the refitted constants, read back
    again = json.loads((tmp_path / "again.json").read_text())[TASK]
    for res in ("native", "degraded"):
        assert again[res] == r[res]
