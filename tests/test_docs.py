"""The README and docs/ against the code: every command line parses with the real parser, every
synopsis lists every option, every config key named exists, every run file column is described,
every relative link resolves, and the README stays short."""

from __future__ import annotations

import argparse
import contextlib
import functools
import io
import re
import shlex
from dataclasses import fields
from pathlib import Path

import pytest

from lunar_dqn import config as config_mod
from lunar_dqn.cli import build_parser
from lunar_dqn.config import Config
from lunar_dqn.io import rundir

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").rglob("*.md"))
PAGES = [README, *DOCS]
README_MAX_LINES = 170
KEYS = {f.name for f in fields(Config)}


def _text(path: Path) -> str:
    return path.read_text()


def _name(path: Path) -> str:
    return str(path.relative_to(ROOT))


def _page(name: str) -> str:
    return _text(ROOT / "docs" / name)


def command_lines(text: str) -> list[str]:
    """Every ``lunar-dqn ...`` command line of a page: lines of code blocks that start with it
    (with their indented continuation lines joined on) and inline code spans that start with it;
    comments after ``#`` dropped."""
    found = []
    for block in re.findall(r"^```[a-z]*\n(.*?)^```", text, flags=re.S | re.M):
        lines = block.splitlines()
        for i, line in enumerate(lines):
            if not line.startswith("lunar-dqn"):
                continue
            joined = [line]
            for more in lines[i + 1:]:
                if not more.startswith(" ") or not more.strip():
                    break
                joined.append(more.strip())
            found.append(" ".join(joined))
    found += re.findall(r"`(lunar-dqn [^`]+)`", text)
    return [re.sub(r"\s+#.*$", "", line).strip() for line in found]


def is_synopsis(line: str) -> bool:
    """A synopsis line shows alternatives and optional parts rather than one command."""
    return any(mark in line for mark in ("[", " | ", "...", "|--", "…"))


@functools.cache
def _parser() -> argparse.ArgumentParser:
    return build_parser()


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
    return dict(action.choices) if action else {}


def _command_parser(words: list[str]) -> tuple[argparse.ArgumentParser, list[str]]:
    """The (sub)parser that the leading words name, and those words."""
    parser, used = _parser(), []
    for word in words:
        sub = _subparsers(parser).get(word)
        if sub is None:
            break
        parser, used = sub, [*used, word]
    return parser, used


def _options(parser: argparse.ArgumentParser) -> set[str]:
    return {o for a in parser._actions for o in a.option_strings}


def _all_lines() -> list[tuple[str, str]]:
    return [(_name(p), line) for p in PAGES for line in command_lines(_text(p))]


@pytest.mark.parametrize(("page", "line"), [x for x in _all_lines() if not is_synopsis(x[1])])
def test_every_command_line_parses(page: str, line: str):
    args = shlex.split(line)[1:]
    if _command_parser(args)[1] == args:  # a command named in prose, e.g. `lunar-dqn reproduce`
        return
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()) as err:
            _parser().parse_args(args)
    except SystemExit as exc:
        assert exc.code == 0 and {"--help", "--version"} & set(args), \
            f"{page}: `{line}` does not parse: {err.getvalue().strip()}"


@pytest.mark.parametrize(("page", "line"), [x for x in _all_lines() if is_synopsis(x[1])])
def test_every_option_of_a_synopsis_exists(page: str, line: str):
    words = shlex.split(line.replace("[", " ").replace("]", " ").replace("|", " "))[1:]
    parser, used = _command_parser([w for w in words if not w.startswith("-")])
    assert used or "--version" in words, f"{page}: `{line}` names no command"
    for word in words:
        if word.startswith("--"):
            option = word.split("=")[0]
            assert option in _options(parser), f"{page}: {option} is not an option of `lunar-dqn {' '.join(used)}`"


@pytest.mark.parametrize("command", ["train", "evaluate", "resume", "record", "watch", "config show",
                                     "config explain", "experiment run", "tune run"])
def test_the_synopses_list_every_option(command: str):
    lines = [line for p in PAGES for line in command_lines(_text(p)) if is_synopsis(line)]
    mine = [line for line in lines if line.startswith(f"lunar-dqn {command} ")]
    assert mine, f"no page has a synopsis of `lunar-dqn {command}`"
    parser, _ = _command_parser(command.split())
    text = " ".join(mine)
    for option in _options(parser):
        if option.startswith("--") and option != "--help":
            assert option in text, f"{option} of `lunar-dqn {command}` is missing from its synopsis"


def test_every_set_key_named_in_the_docs_exists():
    for page in PAGES:
        for key in re.findall(r"--set '?([A-Za-z_][A-Za-z0-9_]*)=", _text(page)):
            assert key in KEYS | {"key", "KEY"}, f"{_name(page)}: --set {key}=... names no config key"


def test_every_config_key_is_described_and_every_key_named_there_exists():
    text = _page("config.md")
    missing = [k for k in KEYS if not re.search(rf"`{k}\b", text)]
    assert not missing, f"config keys not in docs/config.md: {missing}"
    values = {*config_mod.EPSILON_SCHEDULES, *config_mod.LEARNING_RATE_SCHEDULES, *config_mod.LOSSES,
              *config_mod.TRUNCATIONS, *config_mod.REPLAYS, *config_mod.DEVICES,
              *config_mod.COMPILE_MODES, *config_mod.preset_names(), "gravity", "enable_wind", "wind_power",
              "turbulence_power"}
    for section in re.findall(r"^## (?:The paper's symbols|Other keys)\n(.*?)(?=^## |\Z)", text, re.S | re.M):
        for word in re.findall(r"`([a-z][a-z0-9_]*)(?::[^`]*)?`", section):
            assert word in KEYS | values, f"docs/config.md names `{word}`, which is no config key"


def test_every_run_file_column_and_the_lock_are_described():
    files = _page("run-directory.md")
    for column in (*rundir.EPISODE_COLUMNS, *rundir.EVALUATION_COLUMNS):
        assert re.search(rf"\b{column}\b", files), f"column {column} is not in docs/run-directory.md"
    for name in (rundir.LOCK, rundir.CONFIG, rundir.EPISODES, rundir.EVALUATIONS, rundir.TEST, rundir.MODEL,
                 rundir.CURVE):
        assert name in files, f"{name} is not in docs/run-directory.md"


@pytest.mark.parametrize("page", PAGES, ids=_name)
def test_every_relative_link_resolves(page: Path):
    for target in re.findall(r"\]\(([^)\s]+)\)", _text(page)):
        if re.match(r"[a-z]+:", target):
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        assert dest.exists(), f"{_name(page)}: link {target} goes nowhere"
        if anchor and dest.suffix == ".md":
            slugs = {re.sub(r"[^\w -]", "", h.lower()).replace(" ", "-")  # GitHub keeps _ and letters
                     for h in re.findall(r"^#+ (.+)$", _text(dest), re.M)}
            assert anchor in slugs, f"{_name(page)}: link {target}: no heading #{anchor}"


def test_the_readme_is_short_and_links_every_docs_page():
    text = _text(README)
    assert len(text.splitlines()) <= README_MAX_LINES
    for page in (ROOT / "docs").glob("*.md"):
        assert f"(docs/{page.name})" in text, f"the README does not link docs/{page.name}"


def test_the_readme_has_one_runnable_python_block_and_install_notes():
    text = _text(README)
    assert re.search(r"^## Python API\n\n```python\n", text, re.M)
    assert len(re.findall(r"^```python", text, re.M)) == 1
    assert "pip install torch --index-url https://download.pytorch.org/whl/cpu" in text
    assert "tensorboard --logdir runs/" in text
    assert ".venv/bin/activate" in text and ".venv/bin/lunar-dqn" in text


def test_the_synopsis_parser_sees_a_wrong_option():
    """The checks above can fail: a made-up option and a made-up command are caught."""
    parser, used = _command_parser(["train"])
    assert used == ["train"] and "--no-such-option" not in _options(parser)
    assert command_lines("```sh\nlunar-dqn train --seeds 3\n       --out x   # note\n```\n`lunar-dqn resume R`") == [
        "lunar-dqn train --seeds 3 --out x", "lunar-dqn resume R"]
    with pytest.raises(SystemExit), contextlib.redirect_stderr(io.StringIO()):
        build_parser().parse_args(["trian"])


def test_the_readme_states_the_committed_reproduction_as_it_is():
    """The README's row on the paper at full scale counts the runs of the paper's 128 (its
    grids at its seeds; extra seeds are not counted) committed under docs/reproduction/ and
    quotes the headline that the committed report and the runs give, so a run committed without
    the README or the report regenerated fails here."""
    from lunar_dqn.apps.experiments.report import findings_headline
    from lunar_dqn.apps.experiments.specs import load_spec, paper_names
    from lunar_dqn.apps.experiments.verdicts import collect

    folder = ROOT / "docs" / "reproduction"
    grid = {run.id for name in paper_names() for run in load_spec(name).expand()}  # the paper's seeds
    assert len(grid) == 128
    done = sum((folder / "runs" / run_id / rundir.TEST).is_file() for run_id in grid)
    readme = _text(README)
    assert f"{done} of 128 trainings" in readme
    headline, _ = findings_headline(collect(folder))
    assert headline in _text(folder / "report.md")
    assert headline in readme
