"""The README against the code: every command option, run file column and config key is there."""

from __future__ import annotations

import argparse
import re
from dataclasses import fields
from pathlib import Path

import pytest

from lunar_dqn import rundir
from lunar_dqn.cli import build_parser
from lunar_dqn.config import Config

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def _section(title: str) -> str:
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## )", README, flags=re.S | re.M)
    assert match, f"README has no section {title!r}"
    return match[1]


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


@pytest.mark.parametrize("command", ["train", "evaluate", "resume", "record", "watch", "config show"])
def test_the_synopsis_lists_every_option(command: str):
    synopsis = _section("Command line").split("```")[1]
    parser = _subparsers(build_parser())
    words = command.split()
    sub = parser[words[0]]
    if len(words) > 1:
        sub = _subparsers(sub)[words[1]]
    lines = [line for line in synopsis.splitlines()]
    start = next(i for i, line in enumerate(lines) if line.startswith(f"lunar-dqn {command} "))
    block = [lines[start]]
    for line in lines[start + 1:]:
        if line.startswith("lunar-dqn "):
            break
        block.append(line)
    text = " ".join(block)
    for action in sub._actions:
        for option in action.option_strings:
            if option.startswith("--") and option != "--help":
                assert option in text, f"{option} of `lunar-dqn {command}` is missing from the README synopsis"
    assert "--version" in synopsis


def test_every_run_file_column_and_the_lock_are_described():
    files = _section("What a run leaves")
    for column in (*rundir.EPISODE_COLUMNS, *rundir.EVALUATION_COLUMNS):
        assert re.search(rf"\b{column}\b", files), f"column {column} is not in the README's run files"
    assert rundir.LOCK in files


def test_every_config_key_is_in_the_readme():
    missing = [f.name for f in fields(Config) if not re.search(rf"`{f.name}\b", README)]
    assert not missing, f"config keys not in the README: {missing}"


def test_install_notes_say_how_to_get_the_cpu_build():
    assert "pip install torch --index-url https://download.pytorch.org/whl/cpu" in README
    assert "GPU" in _section("Two commands")
