"""Tuning: the trainer's evaluation hook, specs, grouping trials into populations, studies that
resume after SIGKILL, the report."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import torch

import lunar_dqn
from lunar_dqn import rundir
from lunar_dqn.config import Config


def _rows(run: Path, agent: int) -> list[list[str]]:
    with (run / rundir.EPISODES).open() as handle:
        return [r[1:-1] for r in list(csv.reader(handle))[1:] if r[0] == str(agent)]


def test_an_agent_stopped_at_an_evaluation_leaves_the_others_bit_identical(tiny: Config, tmp_path: Path):
    calls: list[tuple[list[int], list[int]]] = []

    def stop_agent_1(agents: np.ndarray, env_steps: np.ndarray, means: np.ndarray) -> list[int]:
        assert agents.shape == env_steps.shape == means.shape and np.isfinite(means).all()
        calls.append((agents.tolist(), env_steps.tolist()))
        return [1] if 1 in agents else []

    tiny = tiny.replace(env_steps=2 * tiny.eval_every)
    plain = lunar_dqn.train(tiny, tmp_path / "plain", seeds=3)
    pruned = lunar_dqn.train(tiny, tmp_path / "pruned", seeds=3, on_evaluation=stop_agent_1)
    every = tiny.eval_every
    assert calls[0] == ([0, 1, 2], [every] * 3) and calls[1] == ([0, 2], [2 * every] * 2)
    assert pruned.env_steps == [tiny.env_steps, every, tiny.env_steps]
    assert pruned.tests[1] is None and plain.tests[1] is not None
    assert json.loads((tmp_path / "pruned" / rundir.TEST).read_text())["agents"][1]["stopped"] is True
    for k in (0, 2):
        assert _rows(tmp_path / "plain", k) == _rows(tmp_path / "pruned", k)
        assert torch.equal(lunar_dqn.load(tmp_path / "plain", agent=k).theta,
                           lunar_dqn.load(tmp_path / "pruned", agent=k).theta)
        assert plain.tests[k]["rewards"] == pruned.tests[k]["rewards"]
    assert _rows(tmp_path / "plain", 1) != _rows(tmp_path / "pruned", 1)
