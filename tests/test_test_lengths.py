"""The test keeps every episode's length and the share that ran to the time limit (a lander that
hovers instead of landing), and tools/backfill_test_lengths.py adds them to an older test.json
only where replaying the test gives the very rewards it holds."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import TINY

import lunar_dqn
from lunar_dqn.io import rundir

_PATH = Path(__file__).resolve().parent.parent / "tools" / "backfill_test_lengths.py"
_spec = importlib.util.spec_from_file_location("backfill_test_lengths", _PATH)
backfill_tool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(backfill_tool)


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short training whose untrained lander hovers: episodes of an 80-step limit end there."""
    out = tmp_path_factory.mktemp("lengths") / "run"
    config = lunar_dqn.make_config("default", overrides={**TINY, "env_steps": 600, "eval_every": 0,
                                                        "test_episodes": 6, "env_kwargs": {"max_episode_steps": 80}})
    lunar_dqn.train(config, out)
    return out


def test_the_test_keeps_each_episodes_length_and_the_share_at_the_time_limit(run: Path):
    agent = rundir.read_test(run)["agents"][0]
    lengths = agent["lengths"]
    assert len(lengths) == 1 and len(lengths[0]) == 6 and all(1 <= n <= 80 for n in lengths[0])
    assert agent["mean_length"] == sum(lengths[0]) / 6
    assert agent["time_limit"] == 80
    assert agent["at_time_limit"] == sum(n == 80 for n in lengths[0]) / 6


def test_lengths_are_backfilled_only_where_the_replayed_test_matches(run: Path, tmp_path: Path):
    kept = json.loads((run / rundir.TEST).read_text())
    old = tmp_path / "old"
    old.mkdir()
    for name in (rundir.CONFIG, rundir.MODEL):
        (old / name).write_bytes((run / name).read_bytes())
    stripped = json.loads(json.dumps(kept))
    for key in ("lengths", "time_limit", "at_time_limit"):
        del stripped["agents"][0][key]
    rundir.write_json(old / rundir.TEST, stripped)
    assert "lengths added" in backfill_tool.backfill(old)
    assert rundir.read_test(old) == kept  # exactly what the test itself wrote
    assert "has lengths already" in backfill_tool.backfill(old)

    stripped["agents"][0]["rewards"][0][0] += 1.0  # a test.json that is not this model's test
    rundir.write_json(old / rundir.TEST, stripped)
    assert "refused" in backfill_tool.backfill(old)
    assert "lengths" not in rundir.read_test(old)["agents"][0]  # left as it was
    (old / rundir.MODEL).unlink()
    assert "no model.safetensors" in backfill_tool.backfill(old)


def test_the_share_at_the_time_limit_counts_only_the_episodes_that_reached_it():
    from lunar_dqn.core.evaluate import summarize_test

    rewards = np.array([[10.0, 20.0, 30.0, 40.0]])
    lengths = np.array([[1000, 999, 500, 1000]])  # two hovered to the limit; 999 landed just before it
    summary = summarize_test(rewards, lengths, epsilon=0.0, seed=0, time_limit=1000)
    assert summary["at_time_limit"] == 0.5 and summary["time_limit"] == 1000
    assert summary["mean_length"] == 874.75 and summary["mean"] == 25.0
    assert "at_time_limit" not in summarize_test(rewards, lengths, epsilon=0.0, seed=0)  # no limit: no share
