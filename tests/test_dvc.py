"""dvc.yaml tells the truth about each stage: the script it runs, every `ise` file that script can
execute (imports followed transitively, at module and function level), and every params section
it loads.

A dep that lies makes DVC reuse stale outputs: a changed module or param that a stage reads but
does not declare leaves `dvc repro` thinking nothing changed.
"""

from __future__ import annotations

import ast
from pathlib import Path

import yaml

from ise.deps import imported_modules, reachable_files

ROOT = Path(__file__).resolve().parents[1]  # the import walk: ise/deps.py
LOADERS = {"load_section", "load_params"}


def _sections_loaded(path: Path) -> set[str]:
    """Params sections a file loads: `load_section(…, "name")` or `load_section(…, NameParams)`;
    `load_params(path)` without a section loads all of them."""
    from ise.params import SECTIONS

    by_class = {cls.__name__: name for name, cls in SECTIONS.items()}
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if not isinstance(node, ast.Call):
            continue
        func = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", None)
        if func not in LOADERS:
            continue
        args = node.args[1:2] + [k.value for k in node.keywords if k.arg in ("name", "section")]
        if func == "load_params" and not args:
            found.update(SECTIONS)
            continue
        (arg,) = args
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            found.add(arg.value)
        elif isinstance(arg, (ast.Name, ast.Attribute)) and (arg.id if isinstance(arg, ast.Name) else arg.attr) in by_class:
            found.add(by_class[arg.id if isinstance(arg, ast.Name) else arg.attr])
        else:
            raise AssertionError(f"{path.relative_to(ROOT)}:{node.lineno}: {func} with a section that is not a "
                                 f"literal name or params class; dvc.yaml's params cannot be checked against it")
    return found


def _declared_params(stage: dict) -> set[str]:
    """`params:` entries of a stage, as `section` or `section.key` (entries of params.yaml only)."""
    out = set()
    for entry in stage.get("params", []):
        if isinstance(entry, str):
            out.add(entry)
        else:
            out.update(k for file, keys in entry.items() if file == "params.yaml" for k in keys)
    return out


def _covered(path: Path, deps: list[str]) -> bool:
    rel = path.relative_to(ROOT).as_posix()
    return any(rel == d.rstrip("/") or rel.startswith(d.rstrip("/") + "/") for d in deps)


def _script(stage: str) -> str:
    """The script a stage runs: stages/<name>.py; the sweep stages sweep_<axis> all run stages/sweep.py."""
    return "stages/sweep.py" if stage.startswith("sweep_") else f"stages/{stage}.py"


PIPELINES = ("dvc.yaml", "experiments/data_scale/dvc.yaml", "experiments/triple_faucet/dvc.yaml", "experiments/door/dvc.yaml",
             "experiments/appearance/dvc.yaml", "experiments/noisy/dvc.yaml", "experiments/latent/dvc.yaml",
             "experiments/power/dvc.yaml")
"""The default pipeline, the data-scale ablation's, the triple faucet's, the door's, the unseen-appearance
replans', the noisy backgrounds', the latent-context baselines' and the larger-T pairs' (their stages run from
the repository root)."""


def _stages(file: str = "dvc.yaml") -> dict:
    stages = yaml.safe_load((ROOT / file).read_text())["stages"]
    assert stages, f"{file} has no stages"
    return stages


def _all_stages() -> list[tuple[str, str, dict]]:
    """(where, name, stage) of every pipeline's stages; ``where`` names the file for the messages."""
    out = []
    for file in PIPELINES:
        for name, stage in _stages(file).items():
            if file != "dvc.yaml":
                assert stage.get("wdir") == "../..", f"{file}:{name} must run from the repository root (wdir: ../..)"
            out.append((name if file == "dvc.yaml" else f"{file}:{name}", name, stage))
    return out


def test_every_stage_is_a_script_named_after_it_and_its_deps_exist():
    stages = _all_stages()
    outs = {next(iter(o)) if isinstance(o, dict) else o for _, _, st in stages
            for kind in ("outs", "metrics", "plots") for o in st.get(kind, [])}
    for where, name, stage in stages:
        script = _script(name)
        assert (ROOT / script).exists(), f"stage {where}: {script} is missing"
        assert script in stage["cmd"], f"stage {where}: cmd does not run {script}"
        assert script in stage.get("deps", []), f"stage {where}: {script} is not a dep"
        for dep in stage.get("deps", []):
            inside = any(o.startswith(dep.rstrip("/") + "/") for o in outs)  # a folder of stages' outputs
            assert (ROOT / dep).exists() or dep in outs or inside, (
                f"stage {where}: dep {dep} is neither a file nor a stage's output")


def test_no_default_stage_depends_on_the_experiment_pipelines():
    # DVC links stages across dvc.yaml files: a root stage depending on an output of the data-scale or
    # triple-faucet pipeline would make the default `dvc repro` run it
    ds_outs = {next(iter(o)) if isinstance(o, dict) else o for file in PIPELINES[1:] for st in _stages(file).values()
               for kind in ("outs", "metrics", "plots") for o in st.get(kind, [])}
    for name, stage in _stages().items():
        for dep in stage.get("deps", []):
            assert not any(dep == o or o.startswith(dep.rstrip("/") + "/") or dep.startswith(o + "/") for o in ds_outs), (
                f"stage {name}: dep {dep} is (or holds) an output of {PIPELINES[1:]}")


def test_deps_cover_every_module_a_stage_can_import():
    for where, name, stage in _all_stages():
        files = reachable_files(ROOT / _script(name))
        missing = sorted(p.relative_to(ROOT).as_posix() for p in files if not _covered(p, stage.get("deps", [])))
        assert not missing, f"stage {where} can execute {missing} but its deps do not cover them"


def test_params_cover_every_section_a_stage_loads():
    for where, name, stage in _all_stages():
        declared = _declared_params(stage)
        for path in reachable_files(ROOT / _script(name)):
            if path.suffix != ".py" or path == ROOT / "ise" / "params.py":  # the loader itself, not a reader
                continue
            for section in _sections_loaded(path):
                assert section in declared or any(d.startswith(section + ".") for d in declared), (
                    f"stage {where}: {path.relative_to(ROOT)} loads params section {section!r}, "
                    f"but its params list neither {section!r} nor one of its keys under params")


def test_the_walk_follows_function_level_and_relative_imports(tmp_path):
    # the walk must find what it claims to: parent packages, package data, function-level imports
    files = {p.relative_to(ROOT).as_posix() for p in reachable_files(ROOT / "stages/report.py")}
    assert {"ise/__init__.py", "ise/eval/__init__.py", "ise/eval/report.py", "ise/constants.py",
            "ise/envs/brick_heights.json"} <= files
    script = tmp_path / "s.py"
    script.write_text("import os\n\ndef f():\n    from ise.data import shards\n")
    got = {p.relative_to(ROOT).as_posix() for p in reachable_files(script) if p != script}
    assert {"ise/__init__.py", "ise/data/__init__.py", "ise/data/shards.py"} <= got
    script.write_text("from . import shards\nfrom ..envs.spec import get_spec\nfrom .. import constants\n")
    assert imported_modules(script, "ise.data") == {"ise", "ise.data", "ise.data.shards", "ise.envs",
                                                     "ise.envs.spec", "ise.envs.spec.get_spec", "ise.constants"}


def _names_read(path: Path) -> set[str]:
    """Attribute names a file reads (``p.tau``) and string constants it holds (``getattr(p, "sr_steps")``,
    a tuple of key names)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Attribute):
            out.add(node.attr)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            out.add(node.value)
    return out


def test_every_params_key_is_read_by_a_stage_that_loads_its_section():
    # params.yaml holds no key that nothing reads: each field of a section is read (as an attribute or by
    # name) somewhere in the code of a stage that loads that section; sections no stage loads are the
    # benchmarks' (action_bench), read by their benchmark script
    from ise.params import SECTIONS

    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    readers: dict[str, set[Path]] = {}
    for _, name, _ in _all_stages():
        files = reachable_files(ROOT / _script(name))
        loaded = set().union(*(_sections_loaded(f) for f in files if f.suffix == ".py" and f.name != "params.py"))
        for section in loaded:
            readers.setdefault(section, set()).update(f for f in files if f.suffix == ".py")
    readers.setdefault("action_bench", set()).add(ROOT / "benchmarks" / "action.py")
    unread = []
    for section, keys in params.items():
        assert section in SECTIONS, f"params.yaml section {section!r} has no schema in ise/params.py"
        assert section in readers, f"params.yaml section {section!r} is loaded by no stage (nor a benchmark)"
        names = set().union(*(_names_read(f) for f in readers[section] if f != ROOT / "ise" / "params.py"))
        # ise/params.py's own methods (sampler(), trials_of()) read fields for the stages that call them
        names |= _names_read(ROOT / "ise" / "params.py") if section in ("train", "evaluate") else set()
        unread += [f"{section}.{k}" for k in keys if k not in names]
    assert not unread, f"params.yaml keys that no stage loading their section reads: {unread}"


def test_every_sweep_axis_has_its_matrix_stage_and_every_sweep_stage_its_axis():
    # params.yaml's sweeps.axes and dvc.yaml's sweep_<axis> stages name the same axes; each stage makes
    # one stage per value (matrix over the axis' values) and depends on its axis' key (and variant)
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    axes = params["sweeps"]["axes"]
    stages = {n[len("sweep_"):]: st for n, st in _stages().items() if n.startswith("sweep_")}
    assert set(stages) == set(axes)
    for axis, st in stages.items():
        assert st["matrix"] == {"point": f"${{sweeps.axes.{axis}.values}}"}, axis
        assert f"--axis {axis} --point ${{item.point}}" in st["cmd"]
        declared = _declared_params(st)
        assert f"sweeps.axes.{axis}.key" in declared and "sweeps.axes" not in declared  # adding a value reruns none
        if axes[axis]["key"] != "variant":
            assert f"sweeps.axes.{axis}.variant" in declared, axis
        outs = {next(iter(o)) if isinstance(o, dict) else o for o in st["outs"]}
        assert outs == {f"data/sweeps/{axis}/${{item.point}}", f"reports/sweeps/{axis}/${{item.point}}"}
