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


# --- hints that work as printed in a fresh shell ---------------------------------------------

def _script(where: Path) -> Path:
    script = where / ".venv" / "bin" / "lunar-dqn"
    script.parent.mkdir(parents=True)
    script.write_text("#!/bin/sh\n")
    script.chmod(0o755)
    return script


def test_hints_name_the_venv_path_when_lunar_dqn_is_not_on_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    from lunar_dqn.cli import commands as cli

    script = _script(tmp_path)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("sys.argv", [str(script), "train"])
    monkeypatch.setenv("PATH", "/usr/bin:/bin")
    monkeypatch.delenv("VIRTUAL_ENV", raising=False)
    assert cli.command() == ".venv/bin/lunar-dqn"  # as `make train` runs it: the venv is not active
    monkeypatch.setenv("PATH", f"{script.parent}:/usr/bin:/bin")
    assert cli.command() == "lunar-dqn"            # installed on PATH (pipx, a user install)
    monkeypatch.setenv("VIRTUAL_ENV", str(tmp_path / ".venv"))
    assert cli.command() == "lunar-dqn"            # this shell activated the venv: the hint is typed there (issue 46)
    monkeypatch.setenv("PATH", "/usr/bin:/bin")    # not on PATH again
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    assert cli.command() == str(script)            # outside the checkout: the absolute path
    monkeypatch.setattr("sys.argv", ["/somewhere/lunar_dqn/cli/__main__.py"])
    monkeypatch.setattr("sys.executable", str(tmp_path / ".venv" / "bin" / "python"))
    assert cli.command() == f"{tmp_path}/.venv/bin/python -m lunar_dqn.cli"  # not a bare python: the venv's


def test_a_library_hint_is_rewritten_to_the_form_that_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                           capsys: pytest.CaptureFixture[str]):
    script = _script(tmp_path)
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.yaml").write_text("agents: []\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("sys.argv", [str(script)])
    monkeypatch.setenv("PATH", "/usr/bin:/bin")
    assert main(["train", "--out", "run", "--no-progress", "--set", "env_steps=100"]) == 2
    err = capsys.readouterr().err
    assert "`.venv/bin/lunar-dqn resume run`" in err and "`lunar-dqn " not in err


def test_watch_without_a_display_names_the_model_it_was_given(monkeypatch: pytest.MonkeyPatch,
                                                              capsys: pytest.CaptureFixture[str], tmp_path: Path):
    import shutil

    from lunar_dqn.io.model_files import model_path

    monkeypatch.chdir(tmp_path)  # the hint's file name depends on the folder's files: not the checkout's
    (tmp_path / "runs" / "my-run").mkdir(parents=True)  # a model that loads: watch checks it before the display
    shutil.copy(model_path("pretrained"), tmp_path / "runs" / "my-run" / "model.safetensors")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    assert main(["watch", "runs/my-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("write a video instead: lunar-dqn record runs/my-run --out landing.gif")
    assert main(["watch", "--pretrained"]) == 2
    assert capsys.readouterr().err.strip().endswith("record --pretrained --out landing.gif")
    assert main(["watch", "runs/no-such-run"]) == 2  # no model there: said before the display
    assert "runs/no-such-run does not exist" in capsys.readouterr().err


def test_a_record_hint_names_a_file_that_does_not_exist_yet(monkeypatch: pytest.MonkeyPatch,
                                                           capsys: pytest.CaptureFixture[str], tmp_path):
    """The README's "Try it" writes landing.gif: the hint after it must not name that file again."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    (tmp_path / "landing.gif").write_bytes(b"GIF89a")
    (tmp_path / "landing-2.gif").write_bytes(b"GIF89a")
    assert main(["watch", "--pretrained"]) == 2
    assert capsys.readouterr().err.strip().endswith("record --pretrained --out landing-3.gif")


# --- messages that name what the user set ----------------------------------------------------

def test_a_continuous_env_id_is_told_to_use_the_discrete_one():
    from lunar_dqn.core.envs import probe_env

    with pytest.raises(ConfigError) as caught:
        probe_env("LunarLanderContinuous-v3", {})
    message = str(caught.value)
    assert "env_kwargs" not in message and "drop continuous" not in message  # the user set no env_kwargs
    assert message.endswith("DQN needs discrete actions: use LunarLander-v3")


def test_continuous_in_env_kwargs_is_told_to_drop_it():
    from lunar_dqn.core.envs import probe_env

    with pytest.raises(ConfigError, match="drop continuous from env_kwargs"):
        probe_env("LunarLander-v3", {"continuous": True})


# --- "solved": a CartPole test judged at its own threshold (the threshold and the small-test warning: test_stats.py)

def test_a_cartpole_test_is_judged_at_475():
    import torch

    from lunar_dqn.core.evaluate import Evaluator, run_test

    evaluator = Evaluator("CartPole-v1", {}, 1, parallel=2)
    try:
        test = run_test(evaluator, lambda obs: torch.zeros(*obs.shape[:2], 2), 1, 2)[0]
    finally:
        evaluator.close()
    assert test is not None and test["solved_at"] == 475.0 and not test["solved"]


def test_evaluate_of_a_few_episodes_says_so(capsys: pytest.CaptureFixture[str]):
    assert main(["evaluate", "--pretrained", "--trials", "1", "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    assert "solved: yes (from 2 episodes only; the paper's test is 10 x 100)" in out


def test_the_summary_shows_the_last_weights_beside_the_tested_best(tmp_path: Path):
    import json

    from lunar_dqn.cli import commands as cli
    from lunar_dqn.io import rundir

    (tmp_path / rundir.EVALUATIONS).write_text(
        ",".join(rundir.EVALUATION_COLUMNS) + "\n"
        "0,90000,200,247.6,10,0,1,1\n1,90000,200,100,10,0,1,1\n0,120000,260,42.9,10,0,1,1\n1,120000,260,180,10,0,1,1\n")
    (tmp_path / rundir.TEST).write_text(json.dumps({"agents": [
        {"tested_weights": "best periodic evaluation (...)", "tested_env_step": 90000, "env_steps": 120000},
        {"tested_weights": "last", "tested_env_step": 120000, "env_steps": 120000}]}))
    assert cli._tested_weights(tmp_path) == [
        "best evaluation at step 90,000 (mean 247.6 on evaluation seeds); last weights: 42.9 at step 120,000",
        "last weights (step 120,000)"]
