"""The package's layering, read from the source with ast (nothing imported): no import cycle, no import
from a lower layer to a higher one, and every import at the top of its file unless it defers a heavy
dependency (so that ``import ise`` and the cheap subpackages stay cheap).

Layers, lowest first (a module may import its own layer's modules and any lower layer's):

0. shared pieces: ``ise`` itself, ``constants``, ``params``, ``distances``, ``stats``, ``video``,
   ``tracking``, ``plots``
1. ``envs``, ``encoders``
2. ``action``, ``data``
3. ``models``
4. ``planning``, ``train`` (the train stage's orchestration)
5. ``baselines``
6. ``eval``
7. ``stages/*.py``
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

LAYERS = [
    {"ise", "ise.constants", "ise.params", "ise.distances", "ise.stats", "ise.video", "ise.tracking", "ise.plots"},
    {"ise.envs", "ise.encoders"},
    {"ise.action", "ise.data"},
    {"ise.models"},
    {"ise.planning", "ise.train"},
    {"ise.baselines"},
    {"ise.eval"},
    {"stages"},
]

HEAVY = {"torch", "lightning", "mlflow", "d3rlpy", "transformers", "ray", "mujoco", "metaworld", "cv2", "diffusers",
         "sklearn", "pyarrow", "webdataset", "imageio", "PIL", "matplotlib", "gymnasium"}
"""Third-party packages slow to import (or optional): the only ones a function may import inside itself."""


def _modules() -> dict[str, Path]:
    mods = {}
    for f in sorted((ROOT / "ise").rglob("*.py")):
        parts = list(f.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = f
    for f in sorted((ROOT / "stages").glob("*.py")):
        mods[f"stages.{f.stem}"] = f
    return mods


MODULES = _modules()


def layer(module: str) -> int:
    for i, names in reversed(list(enumerate(LAYERS))):
        if any(module == n or module.startswith(n + ".") for n in names if n != "ise"):
            return i
    assert module == "ise" or module.split(".")[0] == "ise" and module in MODULES, module
    return 0


def _imports(path: Path) -> list[tuple[str, int, bool]]:
    """(imported name, line, at module level) for every import in the file; ``from a import b`` gives ``a.b``
    when that is a module of the repo, else ``a``."""
    tree = ast.parse(path.read_text())
    top, typing_only = set(), set()
    for node in tree.body:  # an import inside a module-level if / try still runs at import time
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            typing_only |= {id(n) for n in ast.walk(node)}  # never runs: annotations only
        elif isinstance(node, (ast.If, ast.Try)):
            top |= {id(n) for n in ast.walk(node)}
        else:
            top.add(id(node))
    out = []
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno, id(node) in top) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                out.append((sub if sub in MODULES else node.module, node.lineno, id(node) in top))
    return out


def _internal(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


EDGES = {m: [(t, line, top) for name, line, top in _imports(f) if (t := _internal(name)) and t != m]
         for m, f in MODULES.items()}


@functools.cache
def _heavy_at_import() -> dict[str, bool]:
    """Whether importing each module loads a HEAVY package (through its module-level imports, transitively)."""
    direct = {m: any(name.split(".")[0] in HEAVY for name, _, top in _imports(f) if top) for m, f in MODULES.items()}
    heavy = dict(direct)
    changed = True
    while changed:
        changed = False
        for m in MODULES:
            if not heavy[m] and any(heavy[t] for t, _, top in EDGES[m] if top):
                heavy[m] = changed = True
    return heavy


def test_the_layers_name_every_module():
    assert all(layer(m) >= 0 for m in MODULES) and len(MODULES) > 50


def test_no_import_reaches_a_higher_layer():
    up = [f"{m}:{line} imports {t} (layer {layer(m)} → {layer(t)})"
          for m, edges in EDGES.items() for t, line, _ in edges if layer(t) > layer(m)]
    assert not up, "\n".join(up)


def test_no_import_cycle():
    graph = {m: sorted({t for t, _, _ in edges}) for m, edges in EDGES.items()}
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    cycles = []

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for t in graph[m]:
            if state.get(t) == 1:
                cycles.append(" → ".join(stack[stack.index(t):] + [t]))
            elif t not in state:
                visit(t, stack + [t])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [m])
    assert not cycles, "\n".join(cycles)


def test_imports_sit_at_the_top_unless_they_defer_a_heavy_dependency():
    heavy = _heavy_at_import()
    lazy = []
    for m, f in MODULES.items():
        for name, line, top in _imports(f):
            if top:
                continue
            target = _internal(name)
            if target is None and name.split(".")[0] not in HEAVY:
                lazy.append(f"{m}:{line} imports {name} inside a function (not a heavy dependency)")
            elif target is not None and not heavy[target]:
                lazy.append(f"{m}:{line} imports {target} inside a function (importing it is cheap)")
    assert not lazy, "\n".join(lazy)


@pytest.mark.parametrize("module", ["ise", "ise.envs", "ise.encoders", "ise.params", "ise.tracking", "ise.eval.report", "ise.eval.tables", "ise.deps",
                                    "ise.eval.metrics", "ise.distances", "ise.stats"])
def test_cheap_modules_stay_cheap(module):
    assert not _heavy_at_import()[module], f"importing {module} loads a heavy dependency at import time"
