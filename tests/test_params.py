"""ise.params: defaults load from the repo's params files; bad files fail with messages that say what is wrong."""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Annotated, Literal

import pytest
from pydantic import Field, ValidationError

from ise import params as P
from ise.constants import TASKS

ROOT = Path(__file__).resolve().parents[1]


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "params.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def test_repo_params_yaml_holds_the_model_defaults():
    loaded = P.load_params(ROOT / "params.yaml")
    assert set(loaded) == set(P.SECTIONS)
    for name, cls in P.SECTIONS.items():
        assert loaded[name] == cls(), f"params.yaml section {name!r} differs from the model defaults"
    assert loaded["calibrate"].tasks == list(TASKS)
    assert loaded["envs"].image_size == 128


def test_repo_params_yaml_has_every_registered_section_and_key():
    raw = P.read_yaml(ROOT / "params.yaml")
    for name, cls in P.SECTIONS.items():
        assert set(raw[name]) == set(cls.model_fields), name


def test_smoke_params_are_tiny():
    envs = P.load_section(ROOT / "tests" / "params_smoke.yaml", "envs")
    cal = P.load_params(ROOT / "tests" / "params_smoke.yaml", section="calibrate")
    assert envs.image_size == 64
    assert P.load_section(ROOT / "tests" / "params_smoke.yaml", P.CalibrateParams) == cal
    assert (cal.n_seeds, cal.n_offsets, cal.brick_heights, cal.brick_frictions, cal.workers) == (2, 3, 3, 2, 1)


def test_every_field_has_a_docstring():
    for name, cls in P.SECTIONS.items():
        docs = P.field_docs(cls)
        missing = [f for f in cls.model_fields if not docs.get(f)]
        assert not missing, f"section {name!r}: fields without a docstring: {missing}"


def test_partial_section_keeps_defaults_and_sections_are_frozen(tmp_path):
    cal = P.load_section(write(tmp_path, "calibrate:\n  n_seeds: 3\n"), "calibrate")
    assert cal.n_seeds == 3 and cal.n_offsets == P.CalibrateParams().n_offsets
    with pytest.raises(ValidationError, match="frozen"):
        cal.n_seeds = 4  # type: ignore[misc]


def test_unknown_key_names_key_value_suggestion_and_allowed(tmp_path):
    with pytest.raises(P.ParamsError) as e:
        P.load_section(write(tmp_path, "calibrate:\n  n_seedz: 3\n"), "calibrate")
    msg = str(e.value)
    assert "calibrate.n_seedz" in msg
    assert "value 3" in msg
    assert "did you mean 'n_seeds'?" in msg
    assert "seed_start" in msg and "brick_frictions" in msg  # lists the allowed keys


def test_unknown_section_is_rejected_with_suggestion(tmp_path):
    with pytest.raises(P.ParamsError, match=r"calibrat: unknown section; did you mean 'calibrate'\?"):
        P.load_section(write(tmp_path, "calibrat:\n  n_seeds: 3\n"), "envs")
    with pytest.raises(P.ParamsError, match="unknown section"):
        P.load_params(write(tmp_path, "envs: {}\nbogus: {}\n"))
    with pytest.raises(P.ParamsError, match=r"nope: unknown section.*Known sections: envs, calibrate"):
        P.load_section(write(tmp_path, "envs: {}\n"), "nope")


@pytest.mark.parametrize(
    ("yaml_text", "expected"),
    [
        ("calibrate:\n  n_seeds: many\n", ["calibrate.n_seeds", "expected int", "'many'"]),
        ("calibrate:\n  n_seeds: 2.5\n", ["calibrate.n_seeds", "expected int", "2.5"]),
        ("calibrate:\n  n_seeds: true\n", ["calibrate.n_seeds", "expected int", "bool True"]),
        ("calibrate:\n  tasks: push_bar\n", ["calibrate.tasks", "expected a list", "'push_bar'"]),
        ("calibrate:\n  mlflow_experiment: 3\n", ["calibrate.mlflow_experiment", "expected str", "3"]),
        ("calibrate: [1, 2]\n", ["calibrate", "expected a mapping", "[1, 2]"]),
    ],
)
def test_bad_type_names_key_value_and_expected_type(tmp_path, yaml_text, expected):
    with pytest.raises(P.ParamsError) as e:
        P.load_section(write(tmp_path, yaml_text), "calibrate")
    for part in expected:
        assert part in str(e.value)


@pytest.mark.parametrize(
    ("yaml_text", "expected"),
    [
        ("envs:\n  image_size: 16\n", ["envs.image_size", "16", "out of range", "[32, 512]"]),
        ("envs:\n  image_size: 1024\n", ["envs.image_size", "1024", "[32, 512]"]),
        ("envs:\n  frame_stride: 4\n", ["envs.frame_stride", "unknown key", "image_size"]),  # removed: unread
    ],
)
def test_out_of_range_names_key_value_and_bounds(tmp_path, yaml_text, expected):
    with pytest.raises(P.ParamsError) as e:
        P.load_section(write(tmp_path, yaml_text), "envs")
    for part in expected:
        assert part in str(e.value)


def test_bad_choice_in_list_names_index_value_suggestion_and_choices(tmp_path):
    with pytest.raises(P.ParamsError) as e:
        P.load_section(write(tmp_path, "calibrate:\n  tasks: [push_bar, pushbar]\n"), "calibrate")
    msg = str(e.value)
    assert "calibrate.tasks[1]" in msg and "'pushbar'" in msg
    assert "did you mean 'push_bar'?" in msg
    assert all(repr(t) in msg for t in TASKS)
    with pytest.raises(P.ParamsError, match=r"calibrate.tasks: \[\] has length 0"):
        P.load_section(write(tmp_path, "calibrate:\n  tasks: []\n"), "calibrate")


def test_all_errors_of_a_section_are_reported_at_once(tmp_path):
    with pytest.raises(P.ParamsError) as e:
        P.load_params(write(tmp_path, "envs:\n  image_size: 8\ncalibrate:\n  workers: 0\n  n_offsets: 1\n"))
    msg = str(e.value)
    assert "envs.image_size" in msg and "calibrate.workers" in msg and "calibrate.n_offsets" in msg


def test_duplicate_key_and_non_mapping_file_are_rejected(tmp_path):
    with pytest.raises(P.ParamsError, match="duplicate key 'n_seeds'"):
        P.load_section(write(tmp_path, "calibrate:\n  n_seeds: 1\n  n_seeds: 2\n"), "calibrate")
    with pytest.raises(P.ParamsError, match="top level must be a mapping"):
        P.load_params(write(tmp_path, "- 1\n- 2\n"))
    with pytest.raises(P.ParamsError, match="cannot read params file"):
        P.load_params(tmp_path / "missing.yaml")


# A throw-away schema exercising the remaining field types, without registering it.
class _Inner(P.SectionModel):
    lr: float = 1e-3
    """Learning rate."""


class _Rich(P.SectionModel):
    mode: Literal["plan", "identify"] = "plan"
    """Mode."""
    weights: dict[str, Annotated[float, Field(ge=0.0)]] = Field(default_factory=dict)
    """Non-negative weights."""
    size: tuple[int, int] = (32, 32)
    """Height, width."""
    mults: tuple[int, ...] = (1, 2)
    """Channel multipliers."""
    inner: _Inner = Field(default_factory=_Inner)
    """Nested section."""
    seed: int | None = None
    """Optional seed."""
    flag: bool = False
    """A switch."""


@pytest.fixture()
def rich(monkeypatch):
    monkeypatch.setitem(P.SECTIONS, "rich", _Rich)
    return "rich"


def test_rich_types_convert(rich):
    got = P.parse_section(rich, {
        "mode": "identify", "weights": {"a": 1, "b": 0.5}, "size": [64, 48], "mults": [1, 2, 3],
        "inner": {"lr": "1e-4"}, "seed": None, "flag": True,
    })
    assert got == _Rich(mode="identify", weights={"a": 1.0, "b": 0.5}, size=(64, 48), mults=(1, 2, 3),
                        inner=_Inner(lr=1e-4), seed=None, flag=True)
    assert isinstance(got.weights["a"], float) and isinstance(got.size, tuple)
    assert P.parse_section(rich, {"seed": 7}).seed == 7


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ({"mode": "plans"}, ["rich.mode", "'plans'", "did you mean 'plan'?", "Allowed: 'plan', 'identify'"]),
        ({"weights": {"a": -1}}, ["rich.weights.a", "-1.0", "out of range"]),
        ({"size": [1, 2, 3]}, ["rich.size", "expected 2 items", "[1, 2, 3]"]),
        ({"inner": {"lr": "fast"}}, ["rich.inner.lr", "expected float", "'fast'"]),
        ({"inner": {"lrr": 1}}, ["rich.inner.lrr", "did you mean 'lr'?"]),
        ({"seed": "x"}, ["rich.seed", "'x'"]),
        ({"flag": 1}, ["rich.flag", "expected bool", "int 1"]),
    ],
)
def test_rich_types_reject(rich, data, expected):
    with pytest.raises(P.ParamsError) as e:
        P.parse_section(rich, data)
    for part in expected:
        assert part in str(e.value)


def test_params_error_is_a_value_error():
    assert issubclass(P.ParamsError, ValueError)


def test_train_preset_fills_only_the_null_size_fields():
    from ise.models.presets import PRESETS, resolve_train_params

    for preset, sizes in PRESETS.items():
        given = P.TrainParams(preset=preset, batch_size=3, lr=5e-5, seed=7)
        got = resolve_train_params(given)
        assert isinstance(got, P.TrainParams) and given.batch_size == 3 and given.base_channels is None
        assert (got.batch_size, got.lr, got.seed) == (3, 5e-5, 7)  # set fields are kept
        for key, value in sizes.items():
            if key not in ("batch_size", "lr"):
                assert getattr(got, key) == value, (preset, key)
        rest = set(P.TrainParams.model_fields) - set(sizes)
        assert {k: getattr(got, k) for k in rest} == {k: getattr(given, k) for k in rest}


def test_sampler_params_reach_the_planner_and_reject_a_solver_spacing_clash(tmp_path):
    p = P.load_section(write(tmp_path, "evaluate:\n  sampling_steps: 8\n  solver: dpmpp\n"
                                       "  timestep_spacing: trailing\n"), "evaluate")
    assert p.sampler() == {"steps": 8, "solver": "dpmpp", "spacing": "trailing", "guidance_scale": None,
                           "guidance_steps": None}
    with pytest.raises(P.ParamsError, match=r"evaluate: solver dpmpp needs timestep_spacing: trailing"):
        P.load_section(write(tmp_path, "evaluate:\n  solver: dpmpp\n  timestep_spacing: leading\n"), "evaluate")


def test_train_sampler_params_reach_its_plans_and_reject_a_solver_spacing_clash(tmp_path):
    p = P.load_section(write(tmp_path, "train:\n  sampling_steps: 8\n"), "train")
    assert p.sampler() == {"steps": 8, "solver": "dpmpp", "spacing": "trailing"}
    with pytest.raises(P.ParamsError, match=r"train: .*solver dpmpp needs timestep_spacing: trailing"):
        P.load_section(write(tmp_path, "train:\n  sampling_spacing: leading\n"), "train")
    with pytest.raises(P.ParamsError, match=r"needs fewer steps than the 100 training timesteps"):
        P.load_section(write(tmp_path, "train:\n  sampling_steps: 100\n"), "train")
    p = P.load_section(write(tmp_path, "train:\n  sampling_solver: ddim\n  sampling_spacing: leading\n"
                                       "  sampling_steps: 25\n"), "train")
    assert p.sampler() == {"steps": 25, "solver": "ddim", "spacing": "leading"}


@pytest.mark.parametrize("value", [2, 8, -1, "auto", "0,1", "4"])
def test_train_devices_takes_a_count_or_auto_or_a_list(tmp_path, value):
    # `dvc exp run -S train.devices=8` writes an int into params.yaml
    text = f"train:\n  devices: {value if isinstance(value, int) or value == 'auto' else repr(value)}\n"
    assert P.load_section(write(tmp_path, text), "train").devices == value


@pytest.mark.parametrize("value", [0, -2, "gpu", "0,a"])
def test_train_devices_rejects_what_lightning_cannot_take(tmp_path, value):
    text = f"train:\n  devices: {value if isinstance(value, int) else repr(value)}\n"
    with pytest.raises(P.ParamsError, match="train.devices"):
        P.load_section(write(tmp_path, text), "train")


def test_library_defaults_are_the_params_defaults():
    # whoever builds the model or the data in a notebook gets the recipe params.yaml's defaults describe
    import inspect

    from ise.data.datamodule import make_datamodule
    from ise.models.module import UpsamplerModule, VideoDiffusionModule
    from ise.models.presets import PRESETS

    renamed = {"base_channels": "sr_base_channels"}  # UpsamplerModule's width is train.sr_base_channels
    checked = []
    for fn in (VideoDiffusionModule.__init__, VideoDiffusionModule.sample, make_datamodule, UpsamplerModule.__init__):
        for name, par in inspect.signature(fn).parameters.items():
            key = renamed.get(name, name) if fn is UpsamplerModule.__init__ else name
            if fn is VideoDiffusionModule.sample:  # its only train-params keywords are the sampler's
                key = {"solver": "sampling_solver", "spacing": "sampling_spacing"}.get(key)
            if key in P.TrainParams.model_fields and par.default is not inspect.Parameter.empty:
                want = PRESETS["default"][key] if P.default("train", key) is None else P.default("train", key)
                assert par.default == want, f"{fn.__qualname__}({name}={par.default!r}) but train.{key} defaults to {want!r}"
                checked.append(key)
    assert {"p_drop_state", "p_plan", "snr_floor", "balance_tasks", "p_cross", "guidance_scale", "lr",
            "sampling_solver", "sr_base_channels"} <= set(checked)
    # and params.yaml's train section says what the model defaults say
    yaml_train = P.read_yaml(ROOT / "params.yaml")["train"]
    for key in ("p_drop_state", "p_drop_mode", "p_plan", "snr_floor", "balance_tasks", "p_cross", "guidance_scale"):
        assert yaml_train[key] == P.default("train", key), key
