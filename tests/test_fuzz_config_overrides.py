"""Fuzzing `t2lm train --config=NAME:tiny --config.FIELD=VALUE`: field paths of the packaged configs (real
leaves and groups, and typos, wrong case, extra or empty parts, unknown names) with values of every kind (the
field's own kind, and wrong ones: words for numbers, fractions for integers, nan / inf, 25-digit integers,
tuples of the wrong items, unicode, '=' inside).

The property: exit 2 with one line naming the override (`--config.FIELD`), no workdir written; or the run starts
(`train.stages.train_and_evaluate` is reached, stubbed here: no data is loaded, nothing is trained) with the field
holding a value of its default's kind (a finite float, an integer that fits 64 bits, a tuple of the default's
item type).
"""

from __future__ import annotations

import math

import pytest
from fuzzing import fuzz_settings, run_command_checked
from hypothesis import event, given
from hypothesis import strategies as st
from ml_collections import ConfigDict

from t2lm_jax import cli
from t2lm_jax.configs import evaluator, t2m, vqvae

CONFIGS = {"vqvae": vqvae.get_config("tiny"), "t2m": t2m.get_config("tiny"), "evaluator": evaluator.get_config("tiny")}


def _leaves(config: ConfigDict, prefix: str = "") -> dict[str, object]:
    out = {}
    for key, value in config.items():
        path = f"{prefix}{key}"
        if isinstance(value, ConfigDict):
            out[path] = value
            out.update(_leaves(value, f"{path}."))
        else:
            out[path] = value
    return out


FIELDS = {name: _leaves(config) for name, config in CONFIGS.items()}


def _values_for(default) -> st.SearchStrategy[str]:
    """Command-line values for a field of this default: its own kind and wrong ones."""
    wrong = st.one_of(st.sampled_from(["", "abc", "1.5", "1e3", "nan", "inf", "-inf", "True", "None", "9" * 25,
                                       "-" + "9" * 25, "(1,'a')", "{'a': 1}", "[", "é", "x=y", " 3", "0x10"]),
                      st.text(max_size=8))
    if isinstance(default, bool):
        own = st.sampled_from(["true", "false", "True", "False", "1", "0"])
    elif isinstance(default, int):
        own = st.integers(-10**6, 10**6).map(str)
    elif isinstance(default, float):
        own = st.floats(allow_nan=False, allow_infinity=False, width=32).map(repr)
    elif isinstance(default, str):
        own = st.text(max_size=12)
    elif isinstance(default, (tuple, list)):
        own = st.lists(st.integers(0, 10**5), max_size=3).map(lambda items: "(" + "".join(f"{i}," for i in items) + ")")
    else:
        own = st.just("{'a': 1}")
    return st.one_of(own, own, wrong)


@st.composite
def _mutated(draw, path: str) -> str:
    """`path` with a typo, another case, an extra, empty or unknown part."""
    index = draw(st.integers(0, len(path) - 1))
    kind = draw(st.sampled_from(["drop", "double", "swap", "upper", "fixed"]))
    if kind == "drop":
        return path[:index] + path[index + 1:]
    if kind == "double":
        return path[:index] + path[index] + path[index:]
    if kind == "swap" and index + 1 < len(path):
        return path[:index] + path[index + 1] + path[index] + path[index + 2:]
    if kind == "upper":
        return path.upper()
    return draw(st.sampled_from([f"{path}.x", f"{path}.", f".{path}", path.replace(".", "..") if "." in path else
                                 f"{path}..x", f"nosuch.{path}", "nosuch", path.split(".")[0] + ".nosuch"]))


@st.composite
def overrides(draw) -> tuple[str, str, object]:
    """(config name, field path, value): a real field or a mutated one."""
    name = draw(st.sampled_from(sorted(CONFIGS)))
    path = draw(st.sampled_from(sorted(FIELDS[name])))
    default = FIELDS[name][path]
    if draw(st.integers(0, 3)) == 0:
        path = draw(_mutated(path))
    value = draw(_values_for(default))
    return name, path, value


def _field(config: ConfigDict, path: str):
    node = config
    for part in path.split("."):
        node = node[part]
    return node


@pytest.fixture
def started(monkeypatch):
    """The configs that reached train_and_evaluate (stubbed: nothing is loaded or trained)."""
    import t2lm_jax.train.stages as stages

    calls = []
    monkeypatch.setattr(stages, "train_and_evaluate", lambda config, workdir: calls.append((config, workdir)))
    return calls


def _kind_holds(value, default) -> bool:
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, int):
        return isinstance(value, int) and not isinstance(value, bool) and abs(value) < 2**63
    if isinstance(default, float):
        return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if isinstance(default, str):
        return isinstance(value, str)
    if isinstance(default, (tuple, list)) and default:
        kind = type(default[0])
        return isinstance(value, (tuple, list)) and all(
            isinstance(item, (int, float) if kind is float else kind) and not isinstance(item, bool) for item in value)
    return True


@fuzz_settings(300)
@given(case=overrides())
def test_a_config_override_is_refused_naming_it_or_the_run_starts(tmp_path, started, case):
    name, path, value = case
    workdir = tmp_path / "run"
    started.clear()
    override = f"--config.{path}"
    code, err = run_command_checked(["train", f"--config={name}:tiny", f"--workdir={workdir}", f"{override}={value}"],
                                    names=[override])
    event(f"exit {code}")
    assert not workdir.exists()
    if code == 2:
        assert not started, err
        return
    (config, given_workdir), = started
    assert str(given_workdir) == str(workdir)
    default = FIELDS[name].get(path)
    assert path in FIELDS[name], (path, "an unknown field was accepted")
    assert _kind_holds(_field(config, path), default), (path, value, _field(config, path))


@pytest.mark.parametrize("override,message", [
    ("--config.model.widht=8", "--config.model.widht: config.model has no field 'widht' (did you mean "
                               "--config.model.width? its fields: code_dim, depth, dilation_growth, down_levels, "
                               "input_dim, width)"),
    ("--config.MODEL.width=8", "--config.MODEL.width: the config has no field 'MODEL' (did you mean --config.model?"),
    ("--config.model.width.x=8", "--config.model.width.x: config.model.width is a value (int), not a group of fields"),
    ("--config..model=1", "--config..model: not a config field path (overrides are --config.GROUP.FIELD=VALUE"),
    ("--config.model.=1", "--config.model.: not a config field path"),
    ("--config.optim.lr=nan", "--config.optim.lr=nan: must be a finite number"),
    ("--config.optim.lr=-inf", "--config.optim.lr=-inf: must be a finite number"),
    ("--config.optim.decay_steps=abc", "--config.optim.decay_steps: expects a tuple of integers like (800,), got "
                                       "('abc',)"),
    ("--config.optim.decay_steps=(1,'a')", "--config.optim.decay_steps: expects a tuple of integers like (800,)"),
    ("--config.seed=" + "9" * 25, "--config.seed: 25 digits do not fit a 64-bit integer"),
    ("--config.model.width=abc", "--config.model.width=abc"),
    ("--config.stage=foo", "--config.stage='foo': unknown stage"),
])
def test_config_override_messages(tmp_path, capsys, override, message):
    code = cli.main(["t2lm", "train", "--config=vqvae:tiny", f"--workdir={tmp_path / 'run'}", override])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "run").exists()


def test_valid_overrides_reach_the_stage(tmp_path, started):
    code, err = run_command_checked(["train", "--config=vqvae:tiny", f"--workdir={tmp_path / 'run'}",
                                     "--config.model.width=96", "--config.optim.decay_steps=(100,200)",
                                     "--config.data.root=a=b", "--config.optim.lr=0.5"])
    assert code == 0, err
    (config, _), = started
    assert (config.model.width, tuple(config.optim.decay_steps), config.data.root, config.optim.lr) == (
        96, (100, 200), "a=b", 0.5)
