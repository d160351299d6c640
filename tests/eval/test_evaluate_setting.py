"""The evaluate stage keeps finished trials per setting hash: a code change must start afresh."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _stage():
    spec = importlib.util.spec_from_file_location("evaluate_stage", ROOT / "stages" / "evaluate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_code_hash_follows_the_source_of_the_packages_and_nothing_else(tmp_path):
    code_sha1 = _stage()._code_sha1
    (tmp_path / "action" / "tasks").mkdir(parents=True)
    (tmp_path / "other").mkdir()
    decoder = tmp_path / "action" / "tasks" / "bars.py"
    decoder.write_text("MOVE_EPS = 0.01\n")
    (tmp_path / "action" / "calibration.json").write_text("{}")
    before = code_sha1("action", root=tmp_path)
    assert code_sha1("action", root=tmp_path) == before

    (tmp_path / "action" / "__pycache__").mkdir()
    (tmp_path / "action" / "__pycache__" / "bars.cpython-311.pyc").write_bytes(b"\0")
    (tmp_path / "other" / "x.py").write_text("y = 1\n")
    assert code_sha1("action", root=tmp_path) == before  # caches and other packages do not count

    decoder.write_text("MOVE_EPS = 0.02\n")
    assert code_sha1("action", root=tmp_path) != before
    decoder.write_text("MOVE_EPS = 0.01\n")
    (tmp_path / "action" / "calibration.json").write_text('{"push_bar": 1}')
    assert code_sha1("action", root=tmp_path) != before


def test_the_real_packages_hash():
    code_sha1 = _stage()._code_sha1
    h = code_sha1("action", "planning")
    assert len(h) == 40 and h != code_sha1("action")
