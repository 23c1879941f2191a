"""Long commands tell the user what is coming (issue 46, item 3): ``experiment run`` and
``reproduce`` print plan's estimate before they start, a compile is announced, the bar gives no
estimate of the time left until it means something, and a Ctrl-C is acknowledged at once
("stopping after the current step…"), well before the runs have checkpointed."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lunar_dqn.apps.terminal import ProgressDisplay
from lunar_dqn.cli import main
from lunar_dqn.core import stopping
from lunar_dqn.training.progress import Progress

ROOT = Path(__file__).resolve().parents[1]


def test_experiment_run_prints_the_plan_s_estimate_before_it_starts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                     capsys: pytest.CaptureFixture[str]):
    from lunar_dqn.apps.experiments import runner

    seen: list[str] = []

    def not_run(specs, out, **_kwargs):
        seen.append(capsys.readouterr().err)  # what the user had read when the runs began
        return runner.RunSummary(Path(out))

    monkeypatch.setattr(runner, "run_experiments", not_run)
    assert main(["experiment", "run", "gamma", "--out", str(tmp_path / "exp"), "--workers", "2"]) == 0
    assert len(seen) == 1
    assert "12 runs to train in " in seen[0] and "estimate: about" in seen[0] and "on 2 workers" in seen[0], seen
    plan = io.StringIO()
    monkeypatch.setattr(sys, "stdout", plan)
    assert main(["experiment", "plan", "gamma", "--workers", "2"]) == 0
    estimate = next(line for line in plan.getvalue().splitlines() if line.startswith("estimate: "))
    assert estimate in seen[0]  # the very words of plan
    assert main(["experiment", "run", "gamma", "--out", str(tmp_path / "exp"), "--no-progress"]) == 0
    assert "estimate" not in seen[-1]
    assert main(["experiment", "run", "gamma", "--out", str(tmp_path / "exp"), "--workers", "1",
                 "--population-size", "12"]) == 0
    assert "12 runs to train in 1 population; estimate" in seen[-1]  # not "1 populations"


def test_a_compile_is_announced_once_by_the_experiment_bar():
    from lunar_dqn.apps.experiments.runner import _Bar

    bar = _Bar(12, 0, 0, True)
    stream = io.StringIO()
    bar.display._stream, bar.display._tty = stream, False
    note = Progress(phase="compile", note="building the compiled step (first time 10–60 s, cached after)")
    bar.training(0, note)
    bar.training(1, note)
    assert stream.getvalue().count("building the compiled step") == 1


def test_no_estimate_until_a_share_of_the_batch_is_done():
    now = [0.0]
    bar = ProgressDisplay(12, "run", stream=io.StringIO(), clock=lambda: now[0], decimals=1, eta_after=0.02)
    bar.update(0)
    now[0] = 40.0
    bar.update(0.001)  # a compile, then the first steps: 122 hours at this pace
    assert "about ? left" in bar.line()
    now[0] = 100.0
    bar.update(0.6)  # 5% of the runs
    assert "about 31:40 left" in bar.line()


def test_the_training_loop_s_stop_is_acknowledged_at_once(tiny, tmp_path: Path):
    from conftest import stop_at_evaluation

    import lunar_dqn

    stream = io.StringIO()
    with stopping.acknowledge(stream=stream):  # a SIGINT at a known step (the first evaluation), not a report's time
        result = lunar_dqn.train(tiny, tmp_path / "run", on_evaluation=stop_at_evaluation(1))
    assert result.interrupted
    assert stream.getvalue() == stopping.STOPPING_NOTE + "\n"


def test_nothing_is_said_without_a_front_end():
    stopping.requested(signal.SIGINT)  # a worker process: nothing registered, nothing printed, no error


def _first_line_with(proc: subprocess.Popen, text: str, timeout: float) -> tuple[str, float]:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stderr.readline()
        if not line:
            break
        if text in line:
            return line, time.monotonic()
    raise AssertionError(f"no line with {text!r} within {timeout} s")


def test_ctrl_c_is_acknowledged_within_a_second_by_a_population_over_workers(tmp_path: Path):
    """Issue 46: a Ctrl-C at 15 s took effect at 55.5 s with no acknowledgement. The worker pool
    (experiment run, reproduce, tune run and train --seeds N share it) says so at once."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "lunar_dqn.cli", "train", "--seeds", "2", "--workers", "2",
                             "--set", "env_steps=200000", "--set", "compile=off", "--out", str(tmp_path / "run")],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
    try:
        _first_line_with(proc, " steps (", 240)  # a progress line: the workers are up and training
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        line, said = _first_line_with(proc, "stopping after the current step", 60)
        assert said - sent < 1.0, f"acknowledged after {said - sent:.2f} s"
        assert proc.wait(timeout=240) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_tune_run_prints_an_estimate_before_its_first_trial_trains(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                   capsys: pytest.CaptureFixture[str]):
    pytest.importorskip("optuna")
    from lunar_dqn.apps.tune import study

    spec = tmp_path / "spec.yaml"
    spec.write_text("preset: default\noverrides: {env_steps: 6000, test_trials: 1, test_episodes: 5}\n"
                    "space:\n  learning_rate: {log_uniform: [1.0e-4, 3.0e-3]}\nobjective: final_eval\nseeds: 2\n"
                    "trials: 8\n")
    seen: list[str] = []

    def not_trained(*_args, **_kwargs):
        seen.append(capsys.readouterr().err)

    monkeypatch.setattr(study, "_loop", not_trained)
    assert main(["tune", "run", str(spec), "--out", str(tmp_path / "t"), "--workers", "2",
                 "--population-size", "4"]) == 0
    assert len(seen) == 1
    assert "8 trials to train, 2 seeds each, in 2 populations; estimate: about" in seen[0], seen
    assert "on 2 workers" in seen[0]
