"""A training's counters (:class:`TrainState`) by hand, and its checkpoint written and read back:
a new state, episode ends, checkpoint timing, stop reasons in their order, the progress record,
the JSON round trip (and what an older checkpoint lacks), and the refusals of a checkpoint
that does not fit."""

from __future__ import annotations

import json
import math
import warnings
from collections import deque
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
import torch

from lunar_dqn.config import Config
from lunar_dqn.core.learner import Learner
from lunar_dqn.core.memory import FORMAT, ReplayMemory
from lunar_dqn.core.networks import Layout
from lunar_dqn.errors import RunDirError
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint, save_checkpoint
from lunar_dqn.training.budget import Budget
from lunar_dqn.training.population import learner_spec
from lunar_dqn.training.train_state import TrainState, check_tensors, load_training, save_training

LAYOUT = Layout((3, 5, 2))


def test_a_new_state_holds_each_agents_counters_at_their_start():
    s = TrainState.new(3)
    for name, value, dtype in (("env_steps", 0, np.int64), ("episodes", 0, np.int64), ("updates", 0, np.int64),
                               ("active", True, np.bool_), ("stopped", False, np.bool_), ("loss_sum", 0.0, np.float64),
                               ("loss_n", 0, np.int64), ("best_mean", -np.inf, np.float64),
                               ("best_step", -1, np.int64), ("solved_step", -1, np.int64),
                               ("checkpointed_at", 0, np.int64)):
        array = getattr(s, name)
        assert array.dtype == dtype and array.shape == (3,) and (array == value).all(), name
    assert np.isnan(s.solved_mean).all() and s.solved_mean.shape == (3,)
    assert len(s.recent) == 3 and all(r.maxlen == 100 and not r for r in s.recent)
    assert s.recent[0] is not s.recent[1]
    assert s.eval_s == 0.0 and s.eval_count == 0


def test_an_episode_end_gives_its_index_window_mean_and_mean_loss_and_resets_the_loss():
    s = TrainState.new(2)
    s.loss_sum[1], s.loss_n[1] = 6.0, 3
    assert s.end_episode(1, 10.0) == (0, 10.0, 2.0)
    assert s.loss_sum[1] == 0.0 and s.loss_n[1] == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no step taken: NaN, without dividing 0 by 0
        index, mean, loss = s.end_episode(1, 20.0)
    assert (index, mean) == (1, 15.0) and math.isnan(loss)
    for r in range(103):
        s.end_episode(0, float(r))
    assert s.end_episode(0, 103.0)[:2] == (103, float(np.mean(np.arange(4, 104))))  # the last 100 returns
    assert s.episodes.tolist() == [104, 2]


def test_a_checkpoint_is_due_once_one_agent_ended_every_episodes_since_the_last():
    s = TrainState.new(2)
    s.episodes[:] = [5, 2]
    assert s.checkpoint_due(5) and not s.checkpoint_due(6) and not s.checkpoint_due(0)
    s.checkpointed_at[:] = [1, 0]
    assert not s.checkpoint_due(5) and s.checkpoint_due(4) and s.checkpoint_due(2)


def test_each_agents_stop_reason_in_order_of_precedence():
    budget = Budget(by_episodes=True, limit=np.full(7, 10))
    s = TrainState.new(7)
    s.episodes[:] = [10, 3, 3, 10, 10, 9, 10]
    s.stopped[:] = [False, True, True, False, False, False, True]
    s.solved_step[:] = [500, -1, -1, 0, -1, -1, -1]  # -1: not solved; 0 is an env step like any other
    diverged = np.array([True, False, False, False, False, False, False])
    # diverged first; stopped by the population's first solve (outrun) or by a hook (pruned); solved;
    # its budget spent; else its mean reward (a stop rule of the mean)
    assert s.stop_reasons(budget, diverged, ship_first_solved=True) == \
        ["diverged", "outrun", "outrun", "solved", "budget", "mean_reward", "outrun"]
    assert s.stop_reasons(budget, diverged, ship_first_solved=False) == \
        ["diverged", "pruned", "pruned", "solved", "budget", "mean_reward", "pruned"]
    s.solved_step[:] = -1
    assert s.stop_reasons(budget, np.zeros(7, bool), ship_first_solved=True)[:2] == ["budget", "pruned"]
    s.solved_step[3] = 0
    assert s.stop_reasons(budget, np.zeros(7, bool), ship_first_solved=True)[:2] == ["budget", "outrun"]
    steps = Budget(by_episodes=False, limit=np.array([100, 100]))
    two = TrainState.new(2)
    two.env_steps[:], two.episodes[:] = [100, 99], [200, 200]
    assert two.stop_reasons(steps, np.zeros(2, bool), False) == ["budget", "mean_reward"]


def test_the_progress_record_by_hand():
    budget = Budget(by_episodes=False, limit=np.array([100, 200, 300]))
    s = TrainState.new(3)
    s.env_steps[:], s.episodes[:] = [50, 250, 10], [1, 4, 0]
    s.solved_step[:] = [-1, -1, 0]           # agent 2 solved: the rest of its budget counts as done
    s.active[:] = [True, False, True]
    s.recent[0].extend([1.0, 3.0])
    s.recent[1].append(10.0)
    p = s.progress(budget, np.array([0.1, 0.5, 0.3]), steps_per_s=42.0)
    assert (p.episodes, p.env_steps, p.done_units, p.total_units, p.solved) == (5, 310, 50 + 200 + 300, 600, 1)
    assert p.mean_reward == pytest.approx(6.0) and p.epsilon == pytest.approx(0.2)  # ε of the active ones
    assert (p.steps_per_s, p.unit, p.agents) == (42.0, "step", 3)
    s.active[:] = False
    assert s.progress(budget, np.array([0.1, 0.5, 0.3]), 0.0).epsilon == pytest.approx(0.3)  # at the end, all
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no episode yet: NaN, without a mean of nothing
        fresh = TrainState.new(2).progress(Budget(by_episodes=True, limit=np.array([4, 6])), np.ones(2), 0.0)
    assert math.isnan(fresh.mean_reward) and fresh.unit == "episode" and fresh.done_units == 0


def _busy_state() -> TrainState:
    s = TrainState.new(2)
    for i, f in enumerate(fields(s)):
        value = getattr(s, f.name)
        if isinstance(value, np.ndarray):
            value[:] = [1, 0] if value.dtype == bool else [i + 1, i + 2.5 if value.dtype == np.float64 else i + 2]
    s.recent = [deque([1.0, 2.0], maxlen=100), deque([3.0], maxlen=100)]
    s.eval_s, s.eval_count = 2.5, 3
    return s


def test_the_record_round_trips_through_json_and_an_older_checkpoint_gets_its_missing_values():
    s = _busy_state()
    back = TrainState.from_json(json.loads(json.dumps(s.to_json())), 2)
    for f in fields(s):
        mine, theirs = getattr(s, f.name), getattr(back, f.name)
        if isinstance(mine, np.ndarray):
            assert theirs.dtype == mine.dtype and theirs.tolist() == mine.tolist(), f.name
    assert [list(r) for r in back.recent] == [[1.0, 2.0], [3.0]] and all(r.maxlen == 100 for r in back.recent)
    assert (back.eval_s, back.eval_count) == (2.5, 3) and type(back.eval_count) is int
    older = {name: value for name, value in s.to_json().items()
             if name not in ("stopped", "solved_step", "solved_mean", "checkpointed_at")}
    old = TrainState.from_json(older, 2)
    assert old.stopped.tolist() == [False, False] and old.solved_step.tolist() == [-1, -1]
    assert np.isnan(old.solved_mean).all() and old.checkpointed_at.tolist() == [0, 0]
    assert old.stopped.dtype == bool and old.solved_step.dtype == np.int64
    with pytest.raises(KeyError):
        TrainState.from_json({name: value for name, value in s.to_json().items() if name != "env_steps"}, 2)


def _parts(seed: int = 0) -> tuple[Learner, ReplayMemory, torch.Tensor]:
    configs = [Config(seed=seed + k, hidden_sizes=(5,), eval_average=0.1 * k) for k in range(2)]
    learner = Learner(LAYOUT, learner_spec(configs))
    memory = ReplayMemory(2, 8, 3, seeds=[seed, seed + 1], batch_size=2)
    return learner, memory, torch.zeros_like(learner.theta)


def test_a_checkpoint_gives_back_the_learner_memory_best_weights_record_and_the_rest(tmp_path: Path):
    learner, memory, best = _parts()
    gen = np.random.default_rng(0)
    for _ in range(5):
        memory.add(np.arange(2), gen.normal(size=(2, 3)).astype(np.float32), np.array([0, 1]),
                   np.array([1.0, -1.0], np.float32), gen.normal(size=(2, 3)).astype(np.float32), np.zeros(2),
                   np.array([False, True]))
    learner.step(memory.gather(memory.indices(np.arange(4, dtype=np.uint64).reshape(2, 2) * 7919)), np.ones(2, bool))
    best.copy_(learner.theta * 2)
    state = _busy_state()
    save_training(tmp_path, state, learner, memory, best, compiled=True, flat={"wall_s": 1.5, "logs": [3, 4]})
    fresh_learner, fresh_memory, fresh_best = _parts(seed=9)  # other weights, to be overwritten
    back, saved = load_training(tmp_path, fresh_learner, fresh_memory, fresh_best, 2)
    assert back.to_json() == state.to_json()
    assert saved["compiled"] is True and saved["wall_s"] == 1.5 and saved["logs"] == [3, 4]
    assert torch.equal(fresh_best, best)
    for name, value in learner.tensors.items():
        assert torch.equal(fresh_learner.tensors[name], value), name
    for name, value in memory.state()[0].items():
        assert torch.equal(fresh_memory.state()[0][name], value), name
    assert fresh_memory.state()[1] == memory.state()[1]


def _rewrite(run_dir: Path, change) -> None:
    tensors, saved = load_checkpoint(run_dir / rundir.CHECKPOINT)
    change(tensors, saved)
    save_checkpoint(run_dir / rundir.CHECKPOINT, tensors, saved)


def test_a_checkpoint_of_another_memory_format_or_shape_or_with_non_finite_weights_is_refused(tmp_path: Path):
    learner, memory, best = _parts()
    save_training(tmp_path, TrainState.new(2), learner, memory, best, compiled=False, flat={})
    _rewrite(tmp_path, lambda tensors, saved: saved["memory"].pop("format"))
    with pytest.raises(RunDirError) as refused:
        load_training(tmp_path, *_parts(), 2)
    assert str(refused.value) == (f"{tmp_path}: its checkpoint holds a replay memory of format 1 (an older lunar-dqn), "
                                  f"which this version (format {FORMAT}) cannot resume; train it again")
    _rewrite(tmp_path, lambda tensors, saved: saved.pop("memory"))  # crafted: no memory at all
    with pytest.raises(RunDirError, match="format 1"):
        load_training(tmp_path, *_parts(), 2)
    save_training(tmp_path, TrainState.new(2), learner, memory, best, compiled=False, flat={})
    _rewrite(tmp_path, lambda tensors, saved: tensors.update(best_theta=torch.zeros(2, 3)))
    with pytest.raises(RunDirError) as refused:
        load_training(tmp_path, *_parts(), 2)
    assert str(refused.value) == (f"{tmp_path}: the checkpoint's best_theta has shape (2, 3) but config.yaml describes "
                                  "(2, 32); config.yaml was edited or comes from another run")
    save_training(tmp_path, TrainState.new(2), learner, memory, best, compiled=False, flat={})
    tensors = load_checkpoint(tmp_path / rundir.CHECKPOINT)[0]
    check_tensors(tmp_path, tensors, *_parts())   # as written: fits
    older = {name: t for name, t in tensors.items() if not name.startswith("adam_beta") and name != "average"}
    check_tensors(tmp_path, older, *_parts())     # before the β powers and averages were kept: fits
    with pytest.raises(RunDirError, match="memory_obs has shape"):  # and is still checked past them
        check_tensors(tmp_path, {**older, "memory_obs": torch.zeros(2, 3)}, *_parts())
    wrong = {**tensors, "adam_m": torch.zeros(2, 3)}
    with pytest.raises(RunDirError, match=r"adam_m has shape \(2, 3\) but config.yaml describes \(2, 32\)"):
        check_tensors(tmp_path, wrong, *_parts())
    with pytest.raises(RunDirError, match=r"memory_obs has shape None"):
        check_tensors(tmp_path, {n: t for n, t in tensors.items() if n != "memory_obs"}, *_parts())
    for rows, words in (([1], "agent 1;"), ([0, 1], "agents 0, 1;")):
        bad = tensors["theta"].clone()
        bad[rows, 0] = float("nan")
        with pytest.raises(RunDirError) as refused:
            check_tensors(tmp_path, {**tensors, "theta": bad}, *_parts())
        assert str(refused.value) == (f"{tmp_path}: the checkpoint's theta holds values that are not finite (NaN or "
                                      f"inf) for {words} it cannot be resumed: train it again, or restore an intact "
                                      "checkpoint/")
    odd = tensors["memory_obs"].clone()
    odd[0, 0] = float("inf")   # the replay memory's observations are the env's, not checked for finite values
    check_tensors(tmp_path, {**tensors, "memory_obs": odd}, *_parts())
