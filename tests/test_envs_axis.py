"""Environments as an axis (``num_envs`` E per agent): each agent's E envs keep their own n-step
windows in the replay memory, sampling is uniform over all the transitions they hold, every
period counts all the agent's env steps, and a run stays a pure function of its config: the same
seed gives the same run, an agent alone equals it in a population, and a cut mid-episode in every
env resumes exactly. (E = 1 is bit for bit the code before the axis: tools/compare_to_base.py.)"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import TINY, stop_at_evaluation

import lunar_dqn
from lunar_dqn.apps.experiments.specs import run_id
from lunar_dqn.config import Config, check_population, make_config
from lunar_dqn.core.memory import ReplayMemory
from lunar_dqn.errors import ConfigError
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint

# budget 2,502: not a multiple of E, so the last tick steps only some envs
AXIS = dict(TINY, num_envs=4, train_every=4, env_steps=2502, eval_every=500, eval_episodes=2,
            env_kwargs={"max_episode_steps": 120})


def _config(**changes) -> Config:
    return make_config("default", overrides={**AXIS, **changes})


def _rows(run: Path, agent: int | None = None) -> list[dict[str, str]]:
    with (run / rundir.EPISODES).open() as handle:
        rows = [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(handle)]
    if agent is None:
        return rows
    return [{k: v for k, v in r.items() if k != "agent"} for r in rows if r["agent"] == str(agent)]


# ---------------------------------------------------------------------------------------------
# the memory: one ring per env


def _fill(memory: ReplayMemory, steps: list[tuple[int, float, float, bool]]) -> None:
    """Add one env step per item (ring, observation = reward, next observation, ended)."""
    for ring, reward, following, ended in steps:
        memory.add(np.array([ring]), np.full((1, 1), reward, np.float32), np.array([0]),
                   np.array([reward], np.float32), np.full((1, 1), following, np.float32),
                   np.array([ended]), np.array([ended]))


def test_n_step_windows_follow_one_env_and_never_cross_into_another():
    memory = ReplayMemory(1, capacity=40, obs_dim=1, n_step=3, gammas=[0.5], num_envs=2)
    # env 0 rewards 1, 2, 3, ...; env 1 rewards 100, 200, ...; interleaved as a tick stores them
    steps = []
    for t in range(6):
        steps += [(0, t + 1.0, t + 2.0, False), (1, 100.0 * (t + 1), 100.0 * (t + 2), False)]
    _fill(memory, steps)
    assert memory.count.tolist() == [2 * (6 - 2)]  # per ring all steps but the last n - 1
    batch = memory.gather(np.arange(8)[None, :])
    obs, reward = batch["obs"][0, :, 0].numpy(), batch["reward"][0].numpy()
    boot = batch["next_obs"][0, :, 0].numpy()
    for o, r, b in zip(obs, reward, boot, strict=True):
        step = 100.0 if o >= 100 else 1.0  # the env this window started in
        want = o + 0.5 * (o + step) + 0.25 * (o + 2 * step)
        assert r == pytest.approx(want), (o, r)
        assert b == o + 3 * step  # the bootstrap observation is three steps on, in the same env


def test_sampling_is_uniform_over_every_transition_of_the_agents_rings():
    memory = ReplayMemory(2, capacity=12, obs_dim=1, n_step=1, num_envs=3)
    # agent 0: ring 0 holds an episode of 2 steps, ring 1 five steps of which it keeps its share
    # (12 / 3 = 4 transitions, the oldest gone), ring 2 none; agent 1 (rings 3-5) one in ring 5
    _fill(memory, [(0, 1.0, 2.0, False), (0, 2.0, 3.0, True)] + [(1, 10.0 + i, 11.0 + i, False) for i in range(5)]
          + [(5, 99.0, 100.0, False)])
    assert memory.count.tolist() == [2 + 4, 1]
    batch = memory.gather(np.array([np.arange(6), np.zeros(6, np.int64)]))
    assert sorted(batch["obs"][0, :, 0].tolist()) == [1.0, 2.0, 11.0, 12.0, 13.0, 14.0]
    assert batch["obs"][1, :, 0].tolist() == [99.0] * 6
    _fill(memory, [(1, 20.0 + i, 21.0 + i, False) for i in range(3)])
    assert memory.count.tolist() == [2 + 4, 1]
    assert sorted(memory.gather(np.arange(6)[None].repeat(2, 0))["obs"][0, :, 0].tolist()) == \
        [1.0, 2.0, 14.0, 20.0, 21.0, 22.0]


# ---------------------------------------------------------------------------------------------
# training with E envs


@pytest.fixture(scope="module")
def population(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, lunar_dqn.TrainResult]:
    """Two agents (seeds 0, 1) of four envs each, uninterrupted."""
    run = tmp_path_factory.mktemp("axis") / "population"
    return run, lunar_dqn.train(_config(), run, seeds=2, workers=1)


def test_the_budget_counts_every_env_and_is_met_exactly(population):
    run, result = population
    assert result.env_steps == [2502, 2502]
    rows = _rows(run, 0)
    assert {r["env"] for r in rows} == {"0", "1", "2", "3"}  # every env played episodes
    assert [int(r["episode"]) for r in rows] == list(range(len(rows)))


def test_learning_phases_are_counted_in_the_agents_env_steps_at_any_e(tmp_path: Path):
    """One phase of gradient_steps per train_every env steps from learning_starts on, whether a
    tick steps 4 envs (one phase a tick) or 3 (a phase in some ticks): 576 phases of 2 steps."""
    for e in (1, 3, 4):
        result = lunar_dqn.train(_config(num_envs=e, eval_every=0), tmp_path / f"e{e}", workers=1)
        _, state = load_checkpoint(tmp_path / f"e{e}" / rundir.CHECKPOINT)
        assert result.env_steps == [2502]
        assert state["learner"]["adam_steps"] == [2 * ((2500 - 200) // 4 + 1)], e


def test_each_env_explores_at_its_own_step_of_the_schedule(population):
    """ε of env e's step in a tick is the schedule at the agent's step counter + e."""
    run, _ = population
    config = _config()
    horizon = config.epsilon_fraction * config.env_steps
    for row in _rows(run):
        tick = (int(row["env_steps"]) - 1) // 4 * 4  # the agent's steps before that tick (4 a tick)
        step = tick + int(row["env"])
        want = config.epsilon_start + (config.epsilon_min - config.epsilon_start) * min(step / horizon, 1.0)
        assert float(row["epsilon"]) == pytest.approx(want, abs=1e-4)


def test_same_seed_same_run_and_an_agent_alone_equals_it_in_a_population(population, tmp_path: Path):
    run, _ = population
    again = tmp_path / "again"
    lunar_dqn.train(_config(seed=1), again, workers=1)
    assert _rows(again, 0) == _rows(run, 1)
    assert torch.equal(lunar_dqn.load(again).theta, lunar_dqn.load(run, agent=1).theta)


def test_a_cut_mid_episode_in_every_env_resumes_exactly(population, tmp_path: Path):
    run, _ = population
    cut = tmp_path / "cut"
    result = lunar_dqn.train(_config(), cut, seeds=2, workers=1, on_evaluation=stop_at_evaluation(3))
    assert result.interrupted and result.env_steps == [1500, 1500]
    _, state = load_checkpoint(cut / rundir.CHECKPOINT)
    assert all(all(envs) and len(envs) == 4 for envs in state["env_actions"]), "every env mid-episode"
    lunar_dqn.resume(cut)
    assert _rows(cut) == _rows(run)
    for k in range(2):
        assert torch.equal(lunar_dqn.load(cut, agent=k).theta, lunar_dqn.load(run, agent=k).theta)


# ---------------------------------------------------------------------------------------------
# the config


def test_num_envs_is_checked_shared_and_leaves_old_run_ids_alone():
    with pytest.raises(ConfigError, match="num_envs=0 is invalid"):
        _config(num_envs=0)
    with pytest.raises(ConfigError, match="num_envs"):
        check_population([_config(num_envs=2), _config(num_envs=4, seed=1)])
    base = make_config("paper")
    assert run_id(base) == run_id(base.replace(num_envs=1)) != run_id(base.replace(num_envs=2))
    # a run id as it was before num_envs (and the replay keys) existed: the hash of every other key
    import hashlib
    import json

    from lunar_dqn.config import REPLAY_KEYS, SOLVE_KEYS

    old = {k: v for k, v in base.to_dict().items() if k != "num_envs" and k not in {**REPLAY_KEYS, **SOLVE_KEYS}}
    assert run_id(base) == hashlib.sha256(json.dumps(old, sort_keys=True, separators=(",", ":")).encode()
                                          ).hexdigest()[:12]
    # a config saved before num_envs existed trains one env per agent, whatever the default
    assert Config.from_saved({k: v for k, v in _config().to_dict().items() if k != "num_envs"}).num_envs == 1


def test_config_explain_prints_the_replay_ratio(capsys: pytest.CaptureFixture[str]):
    from lunar_dqn.cli import main

    assert main(["config", "explain", "num_envs", "--set", "num_envs=16", "--set", "train_every=16",
                 "--set", "gradient_steps=2", "--set", "batch_size=256"]) == 0
    out = capsys.readouterr().out
    assert "= 32 sampled transitions per env step" in out and "takes 2 gradient step(s)" in out


def test_two_workers_write_the_run_of_one_process(population, tmp_path: Path):
    """The shares' per-env rings, episodes in flight and logs merge into the one-process run."""
    run, _ = population
    lunar_dqn.train(_config(), tmp_path / "shared", seeds=2, workers=2)
    assert _rows(tmp_path / "shared") == _rows(run)
    merged, state = load_checkpoint(tmp_path / "shared" / rundir.CHECKPOINT)
    alone, want = load_checkpoint(run / rundir.CHECKPOINT)
    assert state["next_episode"] == want["next_episode"] and len(state["env_episode"][1]) == 4
    assert torch.equal(merged["memory_obs"], alone["memory_obs"]) and merged["memory_obs"].shape[0] == 2 * 4


def test_sigkill_mid_run_resumes_exactly_in_every_env(population, tmp_path: Path):
    import os
    import signal
    import subprocess
    import sys

    from test_resume_cuts import _KILL_AT_EVALUATION

    run, _ = population
    killed = tmp_path / "killed"
    proc = subprocess.run([sys.executable, "-c", _KILL_AT_EVALUATION, str(run / rundir.CONFIG), str(killed), "4",
                           str(Path(__file__).parent)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    _, state = load_checkpoint(killed / rundir.CHECKPOINT)
    assert (killed / rundir.EPISODES).stat().st_size > state["episodes_csv_bytes"]  # rows to rewind
    assert sum(bool(a) for envs in state["env_actions"] for a in envs) >= 6  # episodes in flight to replay
    lunar_dqn.resume(killed)
    assert _rows(killed) == _rows(run)
