"""What the user reads: values as the user writes them (``--set compile=on``), errors that quote
what was typed, hints that work as printed in a fresh shell, and messages that name what the user
actually set."""

from __future__ import annotations

from pathlib import Path

import pytest

from lunar_dqn import config as config_mod
from lunar_dqn.cli import main
from lunar_dqn.errors import ConfigError


@pytest.mark.parametrize(("typed", "mode"), [("on", "on"), ("off", "off"), ("true", "on"), ("false", "off"),
                                              ("True", "on"), ("OFF", "off"), ("auto", "auto"), ('"on"', "on"),
                                              ("yes", "on"), ("no", "off")])
def test_compile_takes_on_off_true_false_auto_as_written(typed: str, mode: str):
    overrides = config_mod.parse_overrides([f"compile={typed}"])
    assert config_mod.make_config(overrides=overrides).compile == mode


@pytest.mark.parametrize(("line", "mode"), [("compile: on", "on"), ("compile: off", "off"), ("compile: true", "on"),
                                            ("compile: auto", "auto")])
def test_compile_in_a_config_file_as_written(tmp_path: Path, line: str, mode: str):
    path = tmp_path / "c.yaml"
    path.write_text(f"env_steps: 1000\n{line}\n")
    assert config_mod.make_config(config_file=path).compile == mode


def test_the_python_api_takes_a_boolean_compile():
    assert config_mod.make_config(overrides={"compile": True}).compile == "on"
    assert config_mod.make_config(overrides={"compile": False}).compile == "off"


@pytest.mark.parametrize(("item", "message"), [
    ("seed=abc", "--set seed=abc has the wrong type: expected an integer"),
    ("gamma=yes", "--set gamma=yes has the wrong type: expected a finite number"),
    ("capture_video=maybe", "--set capture_video=maybe has the wrong type: expected true or false"),
    ("hidden_sizes=[64, on]", "--set hidden_sizes=[64, on] has the wrong type: expected an integer"),
    ("env_kwargs=off", "--set env_kwargs=off has the wrong type: expected a mapping of keyword: value"),
])
def test_a_set_type_error_quotes_what_was_typed(item: str, message: str):
    with pytest.raises(ConfigError) as caught:
        config_mod.make_config(overrides=config_mod.parse_overrides([item]))
    assert str(caught.value) == message


def test_a_bad_compile_word_is_refused_naming_the_choices(capsys: pytest.CaptureFixture[str]):
    assert main(["config", "show", "--set", "compile=maybe"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "lunar-dqn config: error: compile='maybe' is invalid: expected one of auto, on, off"


def test_a_string_key_takes_what_yaml_would_read_as_a_boolean():
    # YAML reads yes as True: the key is a string, so the user's word is meant
    with pytest.raises(ConfigError, match=r"loss='yes' is invalid: expected one of"):
        config_mod.make_config(overrides=config_mod.parse_overrides(["loss=yes"]))


def test_config_show_with_compile_on(capsys: pytest.CaptureFixture[str]):
    assert main(["config", "show", "--set", "compile=on"]) == 0
    assert "compile: 'on'" in capsys.readouterr().out
