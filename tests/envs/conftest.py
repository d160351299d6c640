"""One env per task for the whole test session: building a model costs ~0.3 s."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="session")
def envs():
    from ise.envs import TASKS, make_env

    built = {t: make_env(t) for t in TASKS}
    yield built
    for env in built.values():
        env.close()
