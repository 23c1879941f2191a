"""The run directory's readers: one per file, what they return, one-line errors for a missing or
damaged file; splitting a population's CSV logs into shares and merging them back keeps every byte."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lunar_dqn.errors import RunDirError
from lunar_dqn.io import rundir

AGENTS = 5


def _population(run: Path) -> None:
    """The logs of 5 agents written as a training writes them: every tick, in agent order, the rows
    of the agents whose episode ended (agents end episodes at different ticks), an evaluation of
    every agent every 10 ticks; no loss before tick 8."""
    run.mkdir(parents=True)
    episodes = rundir.CsvLog(run / rundir.EPISODES, rundir.EPISODE_COLUMNS)
    evaluations = rundir.CsvLog(run / rundir.EVALUATIONS, rundir.EVALUATION_COLUMNS)
    count = [0] * AGENTS
    for tick in range(1, 61):
        for k in range(AGENTS):
            if tick % (k + 3) == 0:
                loss = math.nan if tick < 8 else 0.01 * tick / (k + 1)
                episodes.write([k, count[k], 4 * tick, -100.0 + 3.3 * tick - k, 4 * (k + 3), 0.99 ** tick, loss,
                                tick / 7])
                count[k] += 1
        if tick % 10 == 0:
            for k in range(AGENTS):
                evaluations.write([k, 4 * tick, count[k], 2.5 * tick + k, 10.0, 0.0, tick / 7, tick / 70])
    episodes.close()
    evaluations.close()


@pytest.mark.parametrize("bounds", [[(0, 2), (2, 3), (3, 5)], [(k, k + 1) for k in range(AGENTS)],
                                    [(0, AGENTS)]])
def test_split_then_merge_gives_back_the_same_bytes(tmp_path: Path, bounds: list[tuple[int, int]]):
    _population(tmp_path / "run")
    for name in (rundir.EPISODES, rundir.EVALUATIONS):
        # a training writes "\r\n" line ends (the csv module's), a split or a merge "\n" (as they
        # always have), so the round trip starts from the log split off whole
        whole = tmp_path / "whole" / name
        rundir.split_csv(tmp_path / "run" / name, whole, 0, AGENTS)
        original = whole.read_bytes()
        assert original == (tmp_path / "run" / name).read_bytes().replace(b"\r\n", b"\n")
        shares = [tmp_path / f"share{a}" / name for a, _ in bounds]
        for (a, b), share in zip(bounds, shares, strict=True):
            size = rundir.split_csv(whole, share, a, b)
            assert size == share.stat().st_size
            assert {int(line.split(b",")[0]) for line in share.read_bytes().splitlines()[1:]} <= set(range(b - a))
        size = rundir.merge_csv(tmp_path / "merged" / name, shares, [a for a, _ in bounds])
        assert (tmp_path / "merged" / name).read_bytes() == original and size == len(original)


def test_one_agent_split_is_its_rows_renumbered(tmp_path: Path):
    _population(tmp_path / "run")
    rundir.split_csv(tmp_path / "run" / rundir.EPISODES, tmp_path / "one" / rundir.EPISODES, 2, 3)
    whole, one = rundir.read_episodes(tmp_path / "run"), rundir.read_episodes(tmp_path / "one")
    assert list(one) == [0]
    for column, values in whole[2].items():
        np.testing.assert_array_equal(one[0][column], values)


def test_the_readers_give_columns_per_agent(tmp_path: Path):
    _population(tmp_path / "run")
    episodes = rundir.read_episodes(tmp_path / "run")
    assert sorted(episodes) == list(range(AGENTS))
    assert set(episodes[0]) == set(rundir.EPISODE_COLUMNS) - {"agent"}
    assert list(episodes[1]["episode"]) == list(range(15)) and list(episodes[1]["env_steps"][:2]) == [16, 32]
    assert math.isnan(episodes[0]["loss"][0]) and not math.isnan(episodes[0]["loss"][-1])  # no loss yet: NaN
    evaluations = rundir.read_evaluations(tmp_path / "run")
    assert set(evaluations[4]) == set(rundir.EVALUATION_COLUMNS) - {"agent"}
    assert list(evaluations[4]["env_steps"]) == [40, 80, 120, 160, 200, 240]
    assert list(evaluations[4]["mean_reward"][:2]) == [29.0, 54.0]
    assert rundir.read_evaluations(tmp_path / "elsewhere") == {}   # a run without evaluations


def test_read_test_returns_the_summary_and_refuses_a_missing_or_damaged_file(tmp_path: Path):
    summary = {"wall_s": 1.5, "agents": [{"agent": 0, "mean": 250.0}]}
    rundir.write_json(tmp_path / rundir.TEST, summary)
    assert rundir.read_test(tmp_path) == summary
    with pytest.raises(RunDirError, match="has no test.json"):
        rundir.read_test(tmp_path / "nothing")
    for damaged in ('{"agents": [', "[1, 2]", '{"wall_s": 1}', '{"agents": 5}', "\xff"):
        (tmp_path / rundir.TEST).write_text(damaged, encoding="latin-1")
        with pytest.raises(RunDirError, match="is not a lunar-dqn test.json; it may be corrupt") as info:
            rundir.read_test(tmp_path)
        assert len(str(info.value).splitlines()) == 1


def test_a_damaged_log_is_one_line(tmp_path: Path):
    _population(tmp_path / "run")
    path = tmp_path / "run" / rundir.EPISODES
    path.write_text(path.read_text().replace("0,0,12,", "0,zero,12,", 1))
    with pytest.raises(RunDirError, match="is not a lunar-dqn episodes.csv; it may be corrupt") as info:
        rundir.read_episodes(tmp_path / "run")
    assert len(str(info.value).splitlines()) == 1
    with pytest.raises(RunDirError, match="has no episodes.csv"):
        rundir.read_episodes(tmp_path / "elsewhere")


def test_a_run_directory_is_claimed_by_its_caller_and_left_as_it_was_when_nothing_started(tmp_path: Path):
    """rundir.claimed: a new run's directory is made and locked for the ``with``; a start that fails
    before anything but the lock was written leaves no directory (or the empty one it found); a
    finished run keeps no .lock; the resume refusals come before the lock and write nothing."""
    new = tmp_path / "runs" / "new"
    with pytest.raises(ValueError), rundir.claimed(new, fresh=True):
        assert (new / rundir.LOCK).is_file()
        with pytest.raises(RunDirError, match="is in use by process"):
            rundir.RunLock(new)
        raise ValueError("a bad env")
    assert not (tmp_path / "runs").exists()  # nor the folder above it that it made
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError), rundir.claimed(empty, fresh=True):
        raise ValueError("a bad device")
    assert empty.is_dir() and not any(empty.iterdir())
    with pytest.raises(ValueError), rundir.claimed(new, fresh=True):  # something written: kept for resume
        (new / rundir.CONFIG).write_text("agents: []\n")
        raise ValueError("killed")
    assert (new / rundir.CONFIG).is_file()
    done = tmp_path / "done"
    with rundir.claimed(done, fresh=True):
        (done / rundir.TEST).write_text("{}")
    assert sorted(p.name for p in done.iterdir()) == [rundir.TEST]  # no .lock
    for folder, why in ((tmp_path / "nowhere", "is not a run directory"), (done, "already complete"),
                        (empty, "has no checkpoint to resume from")):
        with pytest.raises(RunDirError, match=why), rundir.claimed(folder, fresh=False):
            pass
    assert not (tmp_path / "nowhere").exists() and not any(empty.iterdir())
