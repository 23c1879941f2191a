"""The one progress display: plain lines off a terminal, an ETA, the test phase, the rate once."""

from __future__ import annotations

import io

from lunar_dqn.apps.terminal import ProgressDisplay, TrainingProgress, format_duration
from lunar_dqn.training.progress import Progress


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_plain_lines_every_few_seconds_when_not_a_terminal():
    out, clock = io.StringIO(), Clock()
    bar = ProgressDisplay(1000, "step", desc="train", every=5, stream=out, clock=clock)
    bar.update(0, {"ep": 0})
    for i in range(1, 20):          # 19 updates half a second apart: 9.5 s
        clock.t += 0.5
        bar.update(50 * i, {"ep": i})
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 3, lines   # at 0 s, at 5 s, and the last state at close
    assert lines[0].startswith("train: 0/1,000 steps (0%)")
    assert lines[1].startswith("train: 500/1,000 steps (50%), 0:05 elapsed, about 0:05 left | ep 10")
    assert lines[-1].startswith("train: 950/1,000 steps (95%)")


def test_eta_from_the_pace_since_the_first_update():
    out, clock = io.StringIO(), Clock()
    bar = ProgressDisplay(1000, "step", every=0, stream=out, clock=clock)
    bar.update(200)
    clock.t += 10
    bar.update(400)                 # 200 steps in 10 s, 600 left: 30 s
    assert bar.eta_s() == 30
    assert "0:10 elapsed, about 0:30 left" in out.getvalue().splitlines()[-1]


def test_disabled_writes_nothing():
    out = io.StringIO()
    with ProgressDisplay(10, "trial", enabled=False, stream=out, every=0) as bar:
        bar.update(5, {"best": 1.0})
    assert out.getvalue() == ""


def test_terminal_bar_shows_eta_and_the_rate_once():
    out = Tty()
    with ProgressDisplay(1000, "step", desc="train", stream=out) as bar:
        bar.update(500, {"steps/s": 250})
    text = out.getvalue()
    assert "500/1,000 steps" in text and "<" in text      # elapsed<remaining
    assert text.count("/s") == text.count("steps/s 250") >= 1  # no tqdm rate beside ours


def _progress(phase: str, **kw) -> Progress:
    base = dict(episodes=3, env_steps=300, done_units=300, total_units=1000, mean_reward=-150.0,
                epsilon=0.5, steps_per_s=120.0, unit="step", phase=phase)
    base.update(kw)
    return Progress(**base)


def test_training_progress_shows_the_final_test_too():
    out, clock = io.StringIO(), Clock()
    with TrainingProgress(stream=out, every=0, clock=clock) as show:
        show(_progress("train"))
        clock.t += 1
        show(_progress("test", test_done=0, test_total=200))
        clock.t += 1
        show(_progress("test", test_done=100, test_total=200))
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("train: 300/1,000 steps")
    assert lines[0].count("/s") == 1 and "steps/s 120" in lines[0]
    assert any(line.startswith("test: 100/200 episodes (50%)") for line in lines)


def test_format_duration():
    assert format_duration(75) == "1:15"
    assert format_duration(3725) == "1:02:05"
    assert format_duration(float("nan")) == "?"


def test_training_reports_the_final_tests_episodes(tiny, tmp_path):
    import lunar_dqn

    seen: list[Progress] = []
    lunar_dqn.train(tiny.replace(env_steps=600, test_episodes=4), tmp_path / "run", seeds=2, workers=1,
                    progress=seen.append)
    test = [p for p in seen if p.phase == "test"]
    assert test and test[0].test_done == 0 and test[0].test_total == 2 * 4
    assert test[-1].test_done == test[-1].test_total == 8
    assert all(p.test_total == 0 for p in seen if p.phase == "train")


def test_the_training_mean_is_named_by_the_episodes_it_covers():
    """Before an agent's 100th episode the mean covers fewer: `mean26`, not `mean100`."""
    out, clock = io.StringIO(), Clock()
    with TrainingProgress(stream=out, every=0, clock=clock) as show:
        show(Progress(episodes=52, env_steps=300, done_units=300, total_units=1000, mean_reward=-180.26,
                      epsilon=0.5, steps_per_s=120, unit="step", phase="train", agents=2))
        clock.t += 1
        show(Progress(episodes=400, env_steps=900, done_units=900, total_units=1000, mean_reward=-80.0,
                      epsilon=0.1, steps_per_s=120, unit="step", phase="train", agents=2))
    first, *_, last = out.getvalue().splitlines()
    assert "mean26 -180.3" in first and "mean100" not in first
    assert "mean100 -80" in last


def test_a_recording_of_one_episode_counts_whole_episodes_and_shows_the_share():
    out, clock = io.StringIO(), Clock()
    bar = ProgressDisplay(1, "episode", desc="record", every=0, stream=out, clock=clock)
    bar.update(0.4)
    bar.close()
    assert out.getvalue().splitlines()[0].startswith("record: 0/1 episode (40%)")  # not "0.4/1" nor "0.0/1"


def test_a_batch_says_how_many_jobs_are_in_their_final_test(capsys):
    """A trained population counts as its runs while it tests: the line says why it sits at 100%."""
    from lunar_dqn.apps.experiments.runner import _Bar
    from lunar_dqn.jobs import BatchTally

    seen = []
    tally = BatchTally(lambda done, steps, testing: seen.append((done, steps, testing)))
    tally.new_batch({0: 2, 1: 2})
    tally.training(0, _progress("train", done_units=500, total_units=1000, env_steps=500))
    tally.training(1, _progress("test", done_units=1000, total_units=1000, env_steps=900))
    assert seen[-1] == (0.5 * 2 + 2, 1400, 1)
    tally.finished(1, 900)
    assert seen[-1] == (2 + 1.0, 1400, 0)
    bar = _Bar(4, 0, 0, enabled=True)  # on stderr
    bar.display.every = 0
    bar.new_batch({0: 4})
    bar.training(0, _progress("test", done_units=1000, total_units=1000, env_steps=900))
    bar.close()
    assert "testing 1 population" in capsys.readouterr().err
