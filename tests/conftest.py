"""Session fixtures shared across test folders: a tiny real collection (smoke params, push bar and open box)
with its embeddings, made once per session when a test asks for it (tests/baselines, tests/smoke)."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
TASKS = ["push_bar", "open_box"]  # one continuous and one two-mode task


def write_params(path: Path, **overrides) -> Path:
    """tests/params_smoke.yaml with ``section={key: value}`` overrides, written to ``path``."""
    params = yaml.safe_load((ROOT / "tests" / "params_smoke.yaml").read_text())
    for name, values in overrides.items():
        params[name].update(values)
    path.write_text(yaml.safe_dump(params, sort_keys=False))
    return path


def _load_script(relpath: str):
    spec = importlib.util.spec_from_file_location(Path(relpath).stem + "_script", ROOT / relpath)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def load_script():
    """``load_script("stages/report.py")``: a repository script (a stage, a benchmark) imported as a module."""
    return _load_script


@pytest.fixture(scope="session")
def smoke_params():
    """``write_params(path, **overrides)``: tests/params_smoke.yaml with per-section overrides, at ``path``."""
    return write_params


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory):
    """``collect`` and ``encode`` run as the stages do (subprocesses) on the smoke params for TASKS."""
    d = tmp_path_factory.mktemp("baselines_data")
    params = write_params(d / "params.yaml", collect={"tasks": TASKS}, encode={"tasks": TASKS},
                          baselines={"tasks": TASKS})
    env = {**os.environ, "MUJOCO_GL": "egl", "MLFLOW_TRACKING_URI": f"sqlite:///{d}/mlflow.db"}
    for args in (["stages/collect.py", "--out", str(d / "raw"), "--report", str(d / "collect.json")],
                 ["stages/encode.py", "--raw", str(d / "raw"), "--out", str(d / "emb"), "--report", str(d / "r.json")]):
        subprocess.run([sys.executable, *args, "--params", str(params)], cwd=ROOT, env=env, check=True, timeout=900,
                       capture_output=True)
    return {"dir": d, "params": params, "raw": d / "raw", "emb": d / "emb"}


# the stage smoke chain takes ~8 of the suite's ~22 minutes run serially on two AVX2 cores: it goes first, so that
# under `make test`'s two pytest-xdist workers the other worker runs the rest beside it (a last-started long
# test would run alone at the end)
_FIRST = ("tests/smoke/test_data_stages.py",)


def pytest_collection_modifyitems(config, items):
    def rank(item) -> int:
        path = Path(str(item.path)).relative_to(ROOT).as_posix()
        return 0 if path in _FIRST else 1 if item.get_closest_marker("slow") else 2

    items.sort(key=rank)  # stable: the collection order within each rank
