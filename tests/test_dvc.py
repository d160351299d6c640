"""dvc.yaml matches the stage scripts: each stage runs stages/<name>.py and depends on what it imports."""

from __future__ import annotations

import ast
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def _ise_imports(path: Path) -> set[str]:
    """Modules under `ise` imported by a script, as repo-relative file or package paths."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        for name in names:
            if name == "ise" or name.startswith("ise."):
                found.add(name)
    return found


def _covered(module: str, deps: list[str]) -> bool:
    rel = module.replace(".", "/")
    candidates = {rel + ".py", rel}
    return any(c == d.rstrip("/") or c.startswith(d.rstrip("/") + "/") for c in candidates for d in deps)


def test_every_stage_is_a_script_named_after_it_with_its_imports_as_deps():
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    assert stages, "dvc.yaml has no stages"
    outs = {next(iter(o)) if isinstance(o, dict) else o for st in stages.values() for o in st.get("outs", [])}
    for name, stage in stages.items():
        script = f"stages/{name}.py"
        assert (ROOT / script).exists(), f"stage {name}: {script} is missing"
        assert script in stage["cmd"], f"stage {name}: cmd does not run {script}"
        deps = stage.get("deps", [])
        assert script in deps, f"stage {name}: {script} is not a dep"
        for module in _ise_imports(ROOT / script):
            assert _covered(module, deps), f"stage {name} imports {module} but dvc.yaml deps do not cover it"
        for dep in deps:
            assert (ROOT / dep).exists() or dep in outs, f"stage {name}: dep {dep} is neither a file nor a stage's output"
