"""Exact resume, cut where it needs what it checks: each cut lands at a deterministic point of the
run (an evaluation, through the ``on_evaluation`` hook the loop calls mid-tick), and each test first
asserts that its cut really needs the piece of state it checks (the best evaluation's weights, CSV
rows past the last checkpoint, an episode in flight), then compares what the run leaves and what its
test used (model.safetensors, test.json's rewards and tested weights, both CSV logs) with one
uninterrupted reference run. Also: keep_best keeps each agent's own best, not the population's."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from conftest import TINY, stop_at_evaluation

import lunar_dqn
from lunar_dqn.config import Config, make_config
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint

# 2 agents, 6 evaluations (every 500 steps), a checkpoint every 4 episodes, keep_best on (default)
CONFIG = dict(TINY, env_steps=3000, eval_every=500, eval_episodes=3)


def _config() -> Config:
    return make_config("default", overrides=dict(CONFIG))


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The uninterrupted run every cut is compared with (2 agents, seeds 0 and 1)."""
    run = tmp_path_factory.mktemp("reference") / "run"
    lunar_dqn.train(_config(), run, seeds=2, workers=1)
    return run


def _csv(run: Path, name: str, drop: tuple[str, ...] = ("wall_s", "eval_s")) -> list[dict[str, str]]:
    with (run / name).open() as handle:
        return [{k: v for k, v in row.items() if k not in drop} for row in csv.DictReader(handle)]


def _test_json(run: Path) -> list[dict]:
    return json.loads((run / rundir.TEST).read_text())["agents"]


def _evaluations(run: Path) -> dict[int, list[tuple[int, float]]]:
    """Per agent, its periodic evaluations as (env step, mean reward), in order."""
    out: dict[int, list[tuple[int, float]]] = {}
    for row in _csv(run, rundir.EVALUATIONS):
        out.setdefault(int(row["agent"]), []).append((int(row["env_steps"]), float(row["mean_reward"])))
    return out


def assert_same_run(run: Path, reference: Path) -> None:
    """``run`` left what ``reference`` left: both logs row for row (wall times aside), the tested
    weights bit for bit, and the test's every episode reward."""
    assert _csv(run, rundir.EPISODES) == _csv(reference, rundir.EPISODES)
    assert _csv(run, rundir.EVALUATIONS) == _csv(reference, rundir.EVALUATIONS)
    for k in range(2):
        assert torch.equal(lunar_dqn.load(run, agent=k).theta, lunar_dqn.load(reference, agent=k).theta)
    got, want = _test_json(run), _test_json(reference)
    assert [a["rewards"] for a in got] == [a["rewards"] for a in want]
    assert [a["tested_weights"] for a in got] == [a["tested_weights"] for a in want]


def _best(evaluations: list[tuple[int, float]]) -> tuple[int, int]:
    """(index, env step) of the first evaluation with the highest mean (keep_best's ``>``)."""
    means = [m for _, m in evaluations]
    i = int(np.argmax(means))
    return i, evaluations[i][0]


def test_ctrl_c_right_after_the_best_evaluation_resumes_to_the_same_tested_weights(reference: Path, tmp_path: Path):
    evaluations = _evaluations(reference)
    agent = next(k for k in (0, 1) if _best(evaluations[k])[0] < len(evaluations[k]) - 1)
    index, step = _best(evaluations[agent])
    # what the cut needs: the agent is tested with its best evaluation's weights, which differ
    # from its last weights, and no later evaluation replaces them
    assert _test_json(reference)[agent]["tested_env_step"] == step
    final = load_checkpoint(reference / rundir.CHECKPOINT)[0]
    assert not torch.equal(final["best_theta"][agent], final["theta"][agent])

    cut = lunar_dqn.train(_config(), tmp_path / "cut", seeds=2, workers=1, on_evaluation=stop_at_evaluation(index + 1))
    assert cut.interrupted and cut.env_steps == [step, step]
    _, state = load_checkpoint(tmp_path / "cut" / rundir.CHECKPOINT)
    assert state["best_step"][agent] == step  # the checkpoint holds the best weights ...
    # ... and episodes in flight
    assert all(all(envs) for envs in state["env_actions"]), "the cut must land mid-episode for every agent"
    lunar_dqn.resume(tmp_path / "cut")
    assert_same_run(tmp_path / "cut", reference)


_KILL_AT_EVALUATION = """
import sys
import lunar_dqn
from lunar_dqn.config import make_configs
sys.path.insert(0, sys.argv[4])
from conftest import stop_at_evaluation
import signal
lunar_dqn.train(make_configs(None, sys.argv[1]), sys.argv[2], on_evaluation=stop_at_evaluation(int(sys.argv[3]),
                signal.SIGKILL))
"""


def test_sigkill_after_rows_past_the_last_checkpoint_resumes_with_the_logs_rewound(reference: Path, tmp_path: Path):
    run = tmp_path / "killed"
    evaluation = 5  # of 6: the last periodic checkpoint lies before it, with episodes logged since
    proc = subprocess.run([sys.executable, "-c", _KILL_AT_EVALUATION, str(reference / rundir.CONFIG), str(run),
                           str(evaluation), str(Path(__file__).parent)], capture_output=True, text=True,
                          timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    _, state = load_checkpoint(run / rundir.CHECKPOINT)
    # what the cut needs: both logs hold rows the checkpoint does not know (resume must cut them),
    # and an episode was in flight at the checkpoint (resume must replay it)
    assert (run / rundir.EPISODES).stat().st_size > state["episodes_csv_bytes"]
    assert (run / rundir.EVALUATIONS).stat().st_size > state["evaluations_csv_bytes"]
    assert any(any(envs) for envs in state["env_actions"])
    assert not (run / rundir.TEST).exists()

    from lunar_dqn.cli import main

    assert main(["resume", str(run), "--no-progress"]) == 0  # the dead process's lock is taken over
    assert_same_run(run, reference)


def test_keep_best_keeps_each_agents_own_best_not_the_populations(reference: Path, tmp_path: Path):
    import time
    from types import SimpleNamespace

    from lunar_dqn.io.run_logs import RunLogs
    from lunar_dqn.training.trainer import Trainer

    evaluations, tested = _evaluations(reference), _test_json(reference)
    for k in range(2):
        assert tested[k]["tested_env_step"] == _best(evaluations[k])[1]
    # scripted evaluations: agent 0 keeps rising; agent 1's best is its first, below agent 0's
    # first, so a population-wide best would never keep agent 1's weights
    means = np.array([[10.0, 5.0], [20.0, 1.0], [30.0, 0.0]])
    (tmp_path / "run").mkdir()
    trainer = Trainer([_config(), _config().replace(seed=1)], tmp_path / "run", fresh=True)
    logs = RunLogs(tmp_path / "run", 2)
    logs.writer = SimpleNamespace(add_scalar=lambda *args: None)
    trainer.scoring._evaluator = SimpleNamespace(
        run=lambda *args: (np.repeat(means[trainer.state.eval_count][:, None], 3, 1), None))
    weights = []
    for step in (500, 1000, 1500):
        trainer.state.env_steps[:] = step
        with torch.no_grad():
            trainer.learner.theta.add_(1.0)  # other weights at every evaluation
        weights.append(trainer.learner.theta.detach().clone())
        trainer.scoring.periodic(trainer.state, trainer.state.env_steps - 1, logs, time.monotonic)
    trainer.envs.close()
    assert trainer.state.best_step.tolist() == [1500, 500] and trainer.state.best_mean.tolist() == [30.0, 5.0]
    best = trainer.scoring.best_theta
    assert torch.equal(best[0], weights[2][0]) and torch.equal(best[1], weights[0][1])


def test_the_saved_weights_score_the_best_evaluation_on_the_evaluation_seeds(reference: Path):
    from lunar_dqn.core.evaluate import Evaluator, eval_seeds

    config = _config()
    policy = lunar_dqn.load(reference)
    rewards, _ = Evaluator(config.env_id, config.env_kwargs, 2, 3).run(policy.batched_q, eval_seeds(3))
    evaluations = _evaluations(reference)
    assert any(_best(evaluations[k])[0] < len(evaluations[k]) - 1 for k in range(2)), \
        "the best evaluation must not be the last, for this test"
    for k in range(2):
        assert rewards[k].mean() == pytest.approx(max(m for _, m in evaluations[k]), abs=1e-3)


def test_an_agent_that_finished_first_never_holds_back_the_checkpoints(tiny, tmp_path, monkeypatch):
    """A population whose agent 1 (greedy from the start: short episodes) ends its 7 episodes while
    agent 0 has 4 of its 6: each episode agent 0 ends afterwards is still checkpointed (the mark
    once followed the furthest agent, so a run's checkpoints stopped when its first agent finished:
    a kill then lost all the rest)."""
    from lunar_dqn.training import trainer

    seen: list[tuple[list[int], list[bool]]] = []
    save = trainer.save_training

    def spy(run_dir: Path, state: Any, *args: Any) -> None:
        seen.append((state.episodes.tolist(), state.active.tolist()))
        save(run_dir, state, *args)

    monkeypatch.setattr(trainer, "save_training", spy)
    base = dict(env_steps=None, eval_every=0, checkpoint_every=1, test_episodes=1)
    lunar_dqn.train([tiny.replace(**base, seed=1, episodes=6),
                     tiny.replace(**base, seed=0, episodes=7, epsilon_start=0.0, epsilon_min=0.0)], tmp_path / "r")
    after = [episodes for episodes, active in seen if active == [True, False]]  # agent 1 done, agent 0 training
    assert after and all(e[1] == 7 for e in after) and after[0][0] < 6, seen  # agent 1 finished ahead
    assert [e[0] for e in after][-2:] == [4, 5], seen  # agent 0's episodes 4 and 5 each checkpointed
    assert seen[-1] == ([6, 7], [False, False])  # and the last, at the end


def test_the_train_state_saves_and_restores_every_field():
    """TrainState's one generic save and restore: every field round-trips through JSON with its
    dtype, and a field an older checkpoint lacks (``stopped``) takes its stated value."""
    import json

    from lunar_dqn.training.train_state import TrainState

    state = TrainState.new(3)
    state.env_steps[:] = [5, 6, 7]
    state.active[1] = False
    state.best_mean[2] = 212.5
    state.recent[0].extend([1.0, 2.0])
    state.checkpointed_at[:] = [4, 0, 4]
    state.eval_s, state.eval_count = 1.5, 4
    data = json.loads(json.dumps(state.to_json()))
    back = TrainState.from_json(data, 3)
    for name, value in vars(state).items():
        got = getattr(back, name)
        if isinstance(value, np.ndarray):
            assert got.dtype == value.dtype and np.array_equal(got, value, equal_nan=got.dtype.kind == "f"), name
        elif name == "recent":
            assert [list(r) for r in got] == [list(r) for r in value] and got[0].maxlen == 100
        else:
            assert got == value and type(got) is type(value), name
    del data["stopped"]  # a checkpoint written before on_evaluation could stop an agent
    assert TrainState.from_json(data, 3).stopped.tolist() == [False] * 3
    del data["checkpointed_at"]  # written before checkpoints were counted per agent: one comes at once
    assert TrainState.from_json(data, 3).checkpointed_at.tolist() == [0] * 3
    assert set(state.to_json()) == set(vars(state))  # nothing left out of the checkpoint


def test_shares_checkpointed_by_two_versions_still_merge():
    """A sharded run upgraded mid-way: one share finished under the old checkpoint format (a scalar
    ``checkpoint_mark``, no ``checkpointed_at``), the other resumed and finished under this one.
    The merge fills what the old share lacked and leaves out the key only it has."""
    import json

    from lunar_dqn.jobs.split import _as_current, _merge_state
    from lunar_dqn.training.train_state import TrainState

    new = TrainState.new(2)
    new.episodes[:] = [9, 8]
    new.checkpointed_at[:] = [9, 8]
    old = json.loads(json.dumps(TrainState.new(1).to_json()))
    del old["checkpointed_at"]
    old["checkpoint_mark"] = 3
    shares = [(old, 1), (json.loads(json.dumps(new.to_json())), 2)]
    for order in (shares, shares[::-1]):
        merged = _merge_state([_as_current(saved, k) for saved, k in order])
        assert "checkpoint_mark" not in merged
        back = TrainState.from_json(merged, 3)
        assert sorted(back.checkpointed_at.tolist()) == [0, 8, 9]
