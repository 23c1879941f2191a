"""Bad input, searched for: any config value or --set string either builds a valid config or
raises one ConfigError whose message is one line; the CLI ends every invalid input with exit 2."""

from __future__ import annotations

import dataclasses

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lunar_dqn.cli import main
from lunar_dqn.config import Config, make_config, parse_overrides
from lunar_dqn.errors import ConfigError

KEYS = [f.name for f in dataclasses.fields(Config)]
VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12), st.lists(st.integers(-5, 600), max_size=4), st.lists(st.floats(-2, 2), max_size=3),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
)


@settings(max_examples=400, deadline=None)
@given(key=st.one_of(st.sampled_from(KEYS), st.text(max_size=10)), value=VALUES)
def test_any_single_value_builds_or_fails_cleanly(key, value):
    try:
        config = Config.from_dict({key: value})
    except ConfigError as exc:
        message = str(exc)
        assert message and "\n" not in message
    else:
        config.validate()  # a config that builds is valid
        assert Config.from_dict(config.to_dict()) == config


@settings(max_examples=300, deadline=None)
@given(text=st.text(max_size=30))
def test_any_set_string_parses_or_fails_cleanly(text):
    try:
        overrides = parse_overrides([text])
        make_config("default", overrides=overrides)
    except ConfigError as exc:
        assert "\n" not in str(exc)


@settings(max_examples=150, deadline=None)
@given(doc=st.dictionaries(st.sampled_from(KEYS + ["preset", "bogus"]), VALUES, max_size=4))
def test_any_config_file_builds_or_fails_cleanly(doc, tmp_path_factory):
    path = tmp_path_factory.mktemp("cfg") / "c.yaml"
    path.write_text(yaml.safe_dump(doc))
    try:
        make_config(config_file=path)
    except ConfigError as exc:
        assert "\n" not in str(exc)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(args=st.lists(st.sampled_from(["--set", "gamma=2", "--seeds", "-1", "x", "--preset", "nope",
                                      "--config", "missing.yaml", "--device", "tpu", "batch_size=0", "--seed",
                                      "-3", "env_id=Nope-v0"]), min_size=1, max_size=6))
def test_cli_bad_arguments_exit_2_without_writing(args, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        code = main(["train", "--no-progress", *args])
    except SystemExit as exc:  # argparse's own exit for unparseable arguments
        code = exc.code
    err = capsys.readouterr().err
    if code == 0:  # cannot happen: every token above is invalid or incomplete on its own
        raise AssertionError(f"{args} trained")
    assert code == 2, (args, code, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "runs").exists() and not any(tmp_path.iterdir())


SPEC_KEYS = ["name", "title", "preset", "config", "overrides", "variants", "axes", "seeds", "cumulative",
             "findings", "figures", "bogus"]


@settings(max_examples=200, deadline=None)
@given(doc=st.dictionaries(st.sampled_from(SPEC_KEYS), st.one_of(
    VALUES, st.lists(st.dictionaries(st.sampled_from(["label", "set", "x"]), VALUES, max_size=2), max_size=3),
    st.dictionaries(st.sampled_from(KEYS[:6] + ["nope"]), st.lists(VALUES, max_size=3), max_size=2)), max_size=5))
def test_any_experiment_spec_parses_or_fails_cleanly(doc):
    from lunar_dqn.experiments.specs import parse_spec

    try:
        spec = parse_spec(doc, "prop", None)
        spec.expand(seeds=1)
    except ConfigError as exc:
        assert str(exc) and "\n" not in str(exc)
