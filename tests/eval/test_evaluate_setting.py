"""The evaluate stage keeps finished trials per setting hash: a code change on a trial's path must start
afresh, and the hash must come from the same import walk that checks dvc.yaml's deps."""

import shutil
from pathlib import Path

import pytest

from ise.deps import code_sha1, reachable_files
from ise.eval import cache, evaluate

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture()
def repo_copy(tmp_path):
    """A copy of the package and its pyproject (package data) to edit without touching the checkout."""
    shutil.copytree(ROOT / "ise", tmp_path / "ise", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    return tmp_path


def test_touching_distances_changes_the_video_and_policy_trial_hashes(repo_copy):
    video, policy = cache.VIDEO_TRIAL_CODE, cache.POLICY_TRIAL_CODE
    before = code_sha1(video, root=repo_copy), code_sha1(policy, root=repo_copy)
    assert before == (code_sha1(video, root=repo_copy), code_sha1(policy, root=repo_copy))  # deterministic
    distances = repo_copy / "ise" / "distances.py"
    distances.write_text(distances.read_text() + "\n# an edit\n")
    after = code_sha1(video, root=repo_copy), code_sha1(policy, root=repo_copy)
    assert after[0] != before[0] and after[1] != before[1]


def test_the_hash_follows_plugin_modules_and_package_data_and_ignores_unreached_files(repo_copy):
    video = cache.VIDEO_TRIAL_CODE
    before = code_sha1(video, root=repo_copy)
    files = {p.relative_to(repo_copy).as_posix() for p in reachable_files(*(repo_copy / e for e in video),
                                                                           root=repo_copy)}
    # per-task decoders are imported by pkgutil discovery, not by name: the walk must still reach them
    assert {"ise/action/tasks/push_bar.py", "ise/action/calibration.json", "ise/distances.py"} <= files
    assert "ise/eval/report.py" not in files and "ise/train.py" not in files
    assert "ise/eval/cache.py" not in files  # what keys the trials is not what they run
    (repo_copy / "ise" / "eval" / "report.py").write_text("# not on a trial's path\n")
    (repo_copy / "ise" / "action" / "__pycache__").mkdir(exist_ok=True)
    (repo_copy / "ise" / "action" / "__pycache__" / "x.pyc").write_bytes(b"\0")
    assert code_sha1(video, root=repo_copy) == before
    decoder = repo_copy / "ise" / "action" / "tasks" / "push_bar.py"
    decoder.write_text(decoder.read_text() + "\n")
    assert code_sha1(video, root=repo_copy) != before


def test_the_video_setting_takes_the_dinov2_kernel_weights_and_only_its_kernels_params(tmp_path):
    from ise.params import load_section

    p = load_section(ROOT / "params.yaml", "evaluate").model_copy(update={"reject_kernel": "dinov2", "upsample": False})
    action = load_section(ROOT / "params.yaml", "action")
    (tmp_path / "video").mkdir()
    (tmp_path / "video" / "last.ckpt").write_bytes(b"a model")
    setting = cache.video_setting(p.model_copy(update={"reject_weights": "/weights/dinov2-small"}), action, tmp_path)
    assert setting["reject_weights"] == "/weights/dinov2-small"
    other = cache.video_setting(p.model_copy(update={"reject_weights": "/weights/dinov2-base"}), action, tmp_path)
    assert cache.state_dir(tmp_path / "s", setting) != cache.state_dir(tmp_path / "s", other)
    l2 = cache.video_setting(p.model_copy(update={"reject_kernel": "l2", "reject_weights": "/w"}), action, tmp_path)
    assert "reject_weights" not in l2 and "mask_dilate" not in l2 and "encode_weights" not in l2  # none read
    masked = cache.video_setting(p.model_copy(update={"reject_kernel": "masked_l2"}), action, tmp_path)
    assert masked["mask_dilate"] == p.mask_dilate


def test_the_memo_root_keeps_the_namespace_in_use_and_the_most_recently_used_others(tmp_path):
    """with_memo marks its namespace used and prunes the root to MEMO_KEEP namespaces, oldest use first;
    the namespace in use survives even when it is the oldest."""
    import os

    root = tmp_path / "memo"
    for i, name in enumerate(["a", "b", "c", "d"]):  # used at t = 1, 2, 3, 4
        (root / name / "plan").mkdir(parents=True)
        (root / name / "plan" / "x.pkl").write_bytes(b"\0" * 10)
        (root / name / ".used").touch()
        os.utime(root / name / ".used", (1_000 + i, 1_000 + i))
    assert cache.prune_memo(root, "a", keep=3) == ["b"]  # a is in use; c and d are the newest others
    assert sorted(d.name for d in root.iterdir()) == ["a", "c", "d"]
    assert (root / "a" / "plan" / "x.pkl").exists()
    paths = cache.with_memo({"memo": str(root)}, {"model_sha1": "m"})
    ns = paths["memo_namespace"]
    assert (root / ns / ".used").exists() and sorted(d.name for d in root.iterdir()) == sorted([ns, "c", "d"])
    assert cache.with_memo({"memo": None}, {}) == {"memo": None}  # no memo root: nothing touched


def test_nothing_pending_starts_no_worker_pool_and_few_jobs_start_as_many_workers(monkeypatch):
    sizes = []

    class _Context:
        def Pool(self, n, **kw):  # noqa: N802 (multiprocessing's name)
            sizes.append(n)
            raise RuntimeError("stop here: only the pool size is under test")

    monkeypatch.setattr(evaluate.mp, "get_context", lambda method: _Context())
    assert list(evaluate._run_local([], 2, ())) == []  # a resumed run: no process spawned
    assert list(evaluate._run_ray([], None, ())) == []  # nor a Ray instance started
    job = evaluate.Job("push_bar", 0, 200000, ("ours",), False)
    with pytest.raises(RuntimeError, match="stop here"):
        list(evaluate._run_local([job], 2, ()))
    with pytest.raises(RuntimeError, match="stop here"):
        list(evaluate._run_local([job] * 5, 2, ()))
    assert sizes == [1, 2]
