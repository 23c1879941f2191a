"""A quick try is quick and never silent: a smaller final test from the command line, a line before
the compiled step is built, progress for evaluate and record, plain lines where a terminal has no
size, and an elapsed time that counts the wait before the first step."""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import pytest

from lunar_dqn.apps.terminal import ProgressDisplay, TrainingProgress
from lunar_dqn.cli import commands as cli

QUICK = ["--set", "env_steps=300", "--set", "learning_starts=64", "--set", "batch_size=32", "--set", "eval_every=0",
         "--set", "compile=off", "--set", "stop_when_solved=false"]


def test_train_takes_the_size_of_its_final_test():
    args = cli.build_parser().parse_args(["train", "--test-trials", "2", "--test-episodes", "7"])
    config = cli._resolve(args)[0]
    assert (config.test_trials, config.test_episodes) == (2, 7)
    help_text = cli.build_parser()._subparsers._group_actions[0].choices["train"].format_help()
    assert "--test-trials N" in help_text and "--test-episodes N" in help_text and "quick try" in help_text


def test_a_quick_train_tests_as_asked_and_says_the_test_is_small(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    out = tmp_path / "run"
    assert cli.main(["train", *QUICK, "--test-trials", "1", "--test-episodes", "2", "--out", str(out),
                     "--no-progress"]) == 0
    agent = json.loads((out / "test.json").read_text())["agents"][0]
    assert (agent["trials"], agent["episodes_per_trial"]) == (1, 2) and len(agent["rewards"][0]) == 2
    out = capsys.readouterr().out
    assert "(from 2 episodes only; the paper's test is 10 x 100)" in out
    assert "test: 1 trial x 2 episodes" in out  # one trial, not "1 trials"
    run = tmp_path / "run"
    assert f"a GIF of it: lunar-dqn record {run} --out {run / 'episodes.gif'}" in out  # a name record will take
    assert "watch it" not in out  # it names record, not watch (issue 46)
    assert not (run / ".lock").exists()  # a finished run keeps no lock file


def test_a_bad_test_size_is_one_line(capsys: pytest.CaptureFixture[str]):
    assert cli.main(["train", *QUICK, "--test-episodes", "0", "--no-progress"]) == 2
    assert capsys.readouterr().err.strip() == "lunar-dqn train: error: test_episodes=0 is invalid: expected at least 1"


def test_the_compiled_step_is_announced_before_it_is_built(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    import lunar_dqn
    from lunar_dqn.core.learner import gradient_steps
    from lunar_dqn.training import compiling
    from lunar_dqn.training.trainer import BUILDING_NOTE, Trainer

    events: list[str] = []

    def step(*args):
        events.append("build")
        return gradient_steps(*args)

    monkeypatch.setattr(compiling, "compile_works", lambda device="cpu": "")
    monkeypatch.setattr(compiling, "step_function", lambda compiled: step if compiled else gradient_steps)
    config = lunar_dqn.make_config(overrides={"env_steps": 300, "learning_starts": 64, "batch_size": 32,
                                              "compile": "on"})
    Trainer([config], tmp_path / "run", fresh=True, progress=lambda p: events.append(f"{p.phase}: {p.note}"))
    assert events[:2] == [f"compile: {BUILDING_NOTE}", "build"]
    assert BUILDING_NOTE == "building the compiled step (first time 10–60 s, cached after)"


def test_the_progress_display_prints_the_compile_note_once():
    from lunar_dqn.training.progress import Progress
    from lunar_dqn.training.trainer import BUILDING_NOTE

    stream = io.StringIO()
    show = TrainingProgress(stream=stream)
    note = Progress(total_units=100, phase="compile", note=BUILDING_NOTE)
    show(note)
    show(note)  # every worker of a population builds its own
    assert stream.getvalue() == BUILDING_NOTE + "\n"


def test_elapsed_counts_the_wait_before_the_first_step():
    from lunar_dqn.training.progress import Progress

    now = [0.0]
    stream = io.StringIO()
    show = TrainingProgress(stream=stream, every=0.0, clock=lambda: now[0])
    now[0] = 75.0  # a long compile: the first progress comes 75 s after the start
    show(Progress(env_steps=10, done_units=10, total_units=1000, epsilon=1.0, steps_per_s=100.0))
    assert "10/1,000 steps (1%), 1:15 elapsed" in stream.getvalue()


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True

    def fileno(self) -> int:
        return 2


def test_a_terminal_of_size_zero_gets_plain_lines(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(os, "get_terminal_size", lambda fd=None: os.terminal_size((0, 0)))
    stream = _Terminal()
    bar = ProgressDisplay(100, "step", stream=stream, every=0.0, clock=lambda: 1.0)
    bar.update(40)
    assert not bar.tty and stream.getvalue().startswith("40/100 steps (40%)")
    monkeypatch.setattr(os, "get_terminal_size", lambda fd=None: os.terminal_size((80, 24)))
    assert ProgressDisplay(100, "step", stream=_Terminal()).tty  # a terminal with a size gets the bar


def test_evaluate_shows_its_progress(capsys: pytest.CaptureFixture[str]):
    assert cli.main(["evaluate", "--pretrained", "--trials", "1", "--episodes", "3"]) == 0
    err = capsys.readouterr().err
    assert "evaluate: 3/3 episodes (100%)" in err and "left" in err  # (stderr here is no terminal: plain lines)
    assert cli.main(["evaluate", "--pretrained", "--trials", "1", "--episodes", "1", "--no-progress"]) == 0
    assert capsys.readouterr().err == ""


def test_record_reports_each_episode_and_the_write(tmp_path: Path):
    from lunar_dqn.io.checkpoint import load
    from lunar_dqn.io.render import record

    calls: list[tuple[float, str]] = []
    done = record(load("pretrained"), tmp_path / "x.mp4", episodes=1, fps=4,
                  on_progress=lambda e, note: calls.append((e, note)))
    shares = [e for e, note in calls if not note]
    assert shares == sorted(shares) and 0 < shares[0] < 0.05 and shares[-1] == 1  # step by step, then done
    assert len(shares) > 100 and calls[-1] == (1, f"writing {done.path} ({done.frames:,} frames)")
