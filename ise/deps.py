"""What code a script can execute: the transitive walk over its `ise` imports, and hashes of it.

One walk serves two consumers that must agree: `tests/test_dvc.py` checks that every file a stage
can execute is one of its dvc.yaml deps, and the evaluate stage keys its trial cache by the hash
of every file its trials can execute (:func:`code_sha1`), so that an edit anywhere on that path
(``ise/distances.py`` included) starts the trials afresh instead of reusing stale ones.

The walk follows ``import`` and ``from … import`` statements anywhere in a file (function level
included), resolves relative imports, adds the parent packages Python executes first, every module of
a plugin package (an ``__init__`` that discovers its folder with ``pkgutil.iter_modules``), and the
package data shipped beside a reached module (pyproject's ``package-data``: the env XMLs, the action
calibration, the brick height table), which that module may read at run time.
"""

from __future__ import annotations

import ast
import hashlib
import tomllib
from collections.abc import Iterable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
"""The repository root (the directory holding `ise/`, `stages/` and `pyproject.toml`)."""
_DISCOVERS = "pkgutil.iter_modules(__path__)"
"""A package ``__init__`` that calls this imports every module of its folder by name (``ise.action.tasks``
registers one decoder per task that way): the walk adds them all."""

__all__ = ["ROOT", "code_sha1", "imported_modules", "reachable_files"]


def _module_file(name: str, root: Path) -> Path | None:
    """The file that executes when module ``name`` is imported (`a/b.py` or `a/b/__init__.py`)."""
    base = root.joinpath(*name.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _package_of(path: Path, root: Path) -> str:
    """The package a file's relative imports start from (`ise.data` for ise/data/shards.py)."""
    if not path.is_relative_to(root):
        return ""
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1])  # for `pkg/__init__.py` that is `pkg` itself


def imported_modules(path: Path, package: str) -> set[str]:
    """Every `ise` module an `import` or `from … import` anywhere in ``path`` (functions included) may
    load, with the parent packages that Python executes first; relative imports resolved from ``package``."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(Path(path).read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            names.add(base)
            names.update(f"{base}.{a.name}" for a in node.names)  # `from pkg import submodule`
    out = set()
    for name in names:
        parts = name.split(".")
        out.update(".".join(parts[: i + 1]) for i in range(len(parts)))
    return {n for n in out if n == "ise" or n.startswith("ise.")}


def _package_data(root: Path) -> dict[Path, list[Path]]:
    """Data files shipped beside the code (pyproject's package-data), by package directory."""
    table = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    out = {}
    for package, globs in table.items():
        folder = root.joinpath(*package.split("."))
        out[folder] = sorted(f for g in globs for f in folder.glob(g) if f.is_file())
    return out


def reachable_files(*scripts: Path, root: Path = ROOT) -> set[Path]:
    """The scripts, every `ise` file reachable from them through imports, and the package data of every
    package reached (absolute paths under ``root``)."""
    root = Path(root).resolve()
    seen = {Path(s).resolve() for s in scripts}
    todo = list(seen)
    while todo:
        path = todo.pop()
        found = [_module_file(name, root) for name in imported_modules(path, _package_of(path, root))]
        if path.name == "__init__.py" and _DISCOVERS in path.read_text():  # a plugin package imports its folder
            found += sorted(path.parent.glob("*.py"))
        for f in found:
            if f is not None and f not in seen:
                seen.add(f)
                todo.append(f)
    data = _package_data(root)
    return seen | {f for p in seen for f in data.get(p.parent, [])}


def code_sha1(entries: Iterable[str | Path], root: Path = ROOT) -> str:
    """sha1 over the path and bytes of every file :func:`reachable_files` finds from ``entries`` (paths
    relative to ``root``, e.g. ``"ise/eval/evaluate.py"``), in a fixed order."""
    root = Path(root).resolve()
    h = hashlib.sha1()
    for f in sorted(reachable_files(*(root / e for e in entries), root=root)):
        h.update(f.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(f.read_bytes())
    return h.hexdigest()
