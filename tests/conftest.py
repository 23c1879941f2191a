"""Shared fixtures: a tiny, fast config for end-to-end training tests; and the rule that turns
the skip of a test CI must run into a failure.

A test marked ``@pytest.mark.ci_required("faults")`` may skip where it cannot run (no mount
rights, no Chromium), but when ``LUNAR_DQN_CI_REQUIRE`` names its group (``.ci/run`` sets
``faults,chromium,ray``, installing the ``ray`` extra), its skip fails the run instead, with the
skip's reason. CUDA tests carry no such mark: CI has no GPU.

The property tests (Hypothesis) draw the same examples on every run (``derandomize``), so that a
stop's CI cannot turn red by the luck of a draw; ``HYPOTHESIS_PROFILE=explore`` draws new ones
(``make test`` with it is how to look for new failures; one found is a fixed example's test).
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hypothesis import settings

from lunar_dqn.config import Config, make_config

torch.set_num_threads(1)
settings.register_profile("ci", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

TINY = dict(hidden_sizes=[32, 32], env_steps=2500, learning_starts=200, memory_size=2000, batch_size=32,
            test_trials=1, test_episodes=3, eval_every=1000, eval_episodes=2, checkpoint_every=4,
            epsilon_fraction=0.3, target_update=100, gradient_steps=2, epsilon_min=0.05,
            n_step=1,  # one-step targets: the tests' setups were sized on them; test_nstep.py covers n > 1
            # the regime the tests were sized on (the default before issue 44): one env, a plain
            # network, no averaged weights, no stop at a solve, ε over a fraction of the budget
            num_envs=1, train_every=4, layer_norm=False, dueling=False, learning_rate=1e-3, eval_average=0.0,
            stop_when_solved=False, epsilon_steps=None)

REQUIRE = "LUNAR_DQN_CI_REQUIRE"
GROUPS = ("faults", "chromium", "ray")  # the groups a ci_required mark may name


@pytest.fixture
def tiny() -> Config:
    """A LunarLander config that trains in a few seconds (it learns nothing useful)."""
    return make_config("default", overrides=dict(TINY))


# a small population trained whole (3 agents in one process) and as two shares trained apart, as
# `train --workers 2` cuts it (agent 0; agents 1-2): what tests of jobs.split and jobs.shares compare.
# Two envs each, 10-step episodes, and agent 2's budget one step short, so that its last tick steps
# one env (rows in a one-process run's order); agent 0 alone keeps averaged evaluation weights.
SHARE_BOUNDS = [(0, 1), (1, 3)]
SHARE_CONFIG = {**TINY, "env_steps": 2000,  # 1,000 ticks of 2 envs: one steps/s scalar
                "num_envs": 2, "env_kwargs": {"max_episode_steps": 10}, "learning_starts": 100,
                "eval_every": 1000, "checkpoint_every": 50, "test_episodes": 1}
SHARE_AGENTS = [{"seed": 0, "eval_average": 0.1}, {"seed": 1}, {"seed": 2, "env_steps": 1999}]


def csv_rows(path: Path, drop: int) -> list[list[str]]:
    """A CSV log's rows, header included, without their last ``drop`` columns (wall-clock times)."""
    import csv

    with path.open() as handle:
        return [row[:-drop] for row in csv.reader(handle)]


@pytest.fixture(scope="module")
def trained_shares(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """{"whole": its run, "share0", "share1": each share's own run}, trained once per test module."""
    import lunar_dqn

    where = tmp_path_factory.mktemp("shares")
    configs = [make_config("default", overrides={**SHARE_CONFIG, **agent}) for agent in SHARE_AGENTS]
    out = {"whole": where / "whole"}
    lunar_dqn.train(configs, out["whole"], workers=1)
    for w, (a, b) in enumerate(SHARE_BOUNDS):
        out[f"share{w}"] = where / f"share{w}"
        lunar_dqn.train(configs[a:b], out[f"share{w}"], workers=1)
    return out


def _required() -> set[str]:
    return {name.strip() for name in os.environ.get(REQUIRE, "").split(",") if name.strip()}


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", f"ci_required(group): where {REQUIRE} names the group, a skip of "
                                       "this test fails the run")
    unknown = _required() - set(GROUPS)
    if unknown:
        raise pytest.UsageError(f"{REQUIRE} names unknown groups {sorted(unknown)}; known: {', '.join(GROUPS)}")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> object:
    outcome = yield
    report = outcome.get_result()
    if not report.skipped:
        return
    groups = {m.args[0] for m in item.iter_markers("ci_required")} & _required()
    if groups:
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        reason = reason.removeprefix("Skipped: ")
        report.outcome = "failed"
        report.longrepr = (f"skipped, but {REQUIRE} requires the {'/'.join(sorted(groups))} tests to run "
                           f"here: {reason}")


def sigint_at(report: int):
    """A ``progress`` callback that sends this process a real SIGINT at its ``report``-th call of
    the training phase (the loop then checkpoints and returns interrupted). Only training-phase
    calls count: they come from inside the loop, where the loop's own SIGINT handler is installed;
    calls of the final test come after the handlers are restored, where a SIGINT would abort
    pytest. A run that ends before the ``report``-th call is simply not interrupted (and the test
    says so). Where the cut must be at a known step, use :func:`stop_at_evaluation`."""
    import os
    import signal

    calls = []

    def progress(_progress) -> None:
        if _progress.phase != "train":
            return
        calls.append(_progress)
        if len(calls) == report:
            os.kill(os.getpid(), signal.SIGINT)

    return progress


def stop_at_evaluation(n: int, sig: int | None = None):
    """An ``on_evaluation`` hook (see :func:`lunar_dqn.train`) that sends this process ``sig``
    (default SIGINT) at the run's ``n``-th periodic evaluation: a cut at a known env step
    (``n * eval_every``), usually mid-episode. The hook runs inside the training loop, where
    SIGINT/SIGTERM reach the loop's own handler (the run finishes that tick, checkpoints and
    returns interrupted) and SIGKILL kills the process there."""
    import os
    import signal

    calls: list[int] = []

    def on_evaluation(agents, env_steps, means) -> None:
        calls.append(int(env_steps[0]))
        if len(calls) == n:
            os.kill(os.getpid(), signal.SIGINT if sig is None else sig)

    return on_evaluation


def run_cli(*args: str | Path, cwd: Path | None = None, timeout: float = 120,
            entry_point: bool = False) -> subprocess.CompletedProcess[str]:
    """``lunar-dqn ARGS`` in ``cwd`` (default: here), text output captured: in this process
    through :func:`lunar_dqn.cli.main` (argparse's exits included), or with ``entry_point`` as
    ``python -m lunar_dqn.cli`` in a subprocess (``timeout`` applies there). In-process is the
    rule: an interpreter start costs seconds here; keep a few entry-point cases per command."""
    if entry_point:
        # One intra-op thread: torch's default on a busy machine makes tiny matmuls 10-20x slower.
        env = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
        return subprocess.run([sys.executable, "-m", "lunar_dqn.cli", *map(str, args)], cwd=cwd, env=env,
                              capture_output=True, text=True, timeout=timeout)
    from lunar_dqn.cli import main

    out, err, here = io.StringIO(), io.StringIO(), os.getcwd()
    os.chdir(cwd or here)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main([str(a) for a in args])
            except SystemExit as exc:  # argparse: --help, --version, usage errors
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(["lunar-dqn", *map(str, args)], code, out.getvalue(), err.getvalue())


def one_error_line(err: str) -> str:
    """The message of a one-line refusal: exactly one ``error:`` line and no traceback (other lines,
    e.g. a library's warning, may come beside it)."""
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]
