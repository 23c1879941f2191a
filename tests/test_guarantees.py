"""Guarantees checked where the wrong value would differ (issue 30): a one-step transition that
ends its episode by truncation, where ``done`` and ``ended`` disagree; and a rerun whose grouping
changed, where a job named by its place in the batch would take another population's
checkpoint."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest
import yaml

from lunar_dqn import jobs
from lunar_dqn.core.learner import done_flags
from lunar_dqn.core.memory import ReplayMemory
from lunar_dqn.io import rundir


def _play(mem: ReplayMemory, steps, truncation: str) -> None:
    """One agent's steps ``(obs, reward, next_obs, end)``, end "" / "terminated" / "truncated"."""
    for obs, reward, next_obs, end in steps:
        terminated, truncated = np.array([end == "terminated"]), np.array([end == "truncated"])
        mem.add(np.array([0]), np.full((1, 2), obs, np.float32), np.array([0]), np.array([reward], np.float32),
                np.full((1, 2), next_obs, np.float32), done_flags(terminated, truncated, truncation),
                terminated | truncated)


@pytest.mark.parametrize(("end", "truncation", "done"), [("truncated", "bootstrap", 0.0),
                                                         ("truncated", "terminal", 1.0),
                                                         ("terminated", "bootstrap", 1.0)])
def test_a_one_step_episode_end_bootstraps_from_its_final_observation(end: str, truncation: str, done: float):
    # the episode's last step (obs 1 -> final obs 2) ends it; the next episode starts at 10, so row
    # t + 1 holds 10: under truncation: bootstrap the target must still bootstrap from 2 (done 0)
    mem = ReplayMemory(1, capacity=4, obs_dim=2)
    _play(mem, [(0, 1, 1, ""), (1, 2, 2, end), (10, 3, 11, "")], truncation)
    batch_ = mem.gather(np.arange(3)[None])
    assert batch_["obs"][0, :, 0].tolist() == [0.0, 1.0, 10.0]
    assert batch_["next_obs"][0, :, 0].tolist() == [1.0, 2.0, 11.0]  # never the next episode's first (10)
    assert batch_["done"][0].tolist() == [0.0, done, 0.0]


# ------------------------------------------------------------------------------------------
# a job's run directory: named by its configs, never by its place in the batch


def _configs(*seeds: int) -> list[dict]:
    from lunar_dqn.config import Config

    return [Config(seed=s).to_dict() for s in seeds]


def test_a_jobs_directory_is_named_by_its_configs_not_its_place(tmp_path: Path):
    a = jobs.resumable_job(0, _configs(0, 1), tmp_path, {})
    assert jobs.resumable_job(3, _configs(0, 1), tmp_path, {}).run_dir == a.run_dir  # same configs, other place
    assert jobs.resumable_job(0, _configs(0, 2), tmp_path, {}).run_dir != a.run_dir  # other seed, same place
    assert jobs.resumable_job(0, _configs(1, 0), tmp_path, {}).run_dir != a.run_dir  # other order: other agents
    assert jobs.resumable_job(0, _configs(0), tmp_path, {}).run_dir != a.run_dir
    assert jobs.resumable_job(0, _configs(0, 1), None, {}).run_dir is None  # Ray: a temporary one


def test_remove_stale_keeps_exactly_the_directories_of_the_jobs_given(tmp_path: Path):
    keep = [jobs.resumable_job(i, _configs(i), tmp_path, {}) for i in range(2)]
    for job in keep:
        Path(job.run_dir).mkdir()
    (tmp_path / "job-0").mkdir()  # another grouping's leftovers
    (tmp_path / "stray.txt").write_text("x")
    jobs.remove_stale(tmp_path, keep)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(Path(j.run_dir).name for j in keep)


def test_a_rerun_whose_grouping_changed_trains_every_population_from_its_own_start(tmp_path: Path, monkeypatch):
    """Cut an experiment inside its population of two runs (a checkpoint under tmp/), then rerun
    it with populations of one: no new population resumes the old one's checkpoint, and
    every run equals the same experiment run uncut with populations of one."""
    from lunar_dqn.apps.experiments import runner
    from lunar_dqn.apps.experiments.specs import load_spec
    from lunar_dqn.io.run_logs import RunLogs

    spec_path = tmp_path / "g.yaml"
    spec_path.write_text(yaml.safe_dump({
        "name": "g", "title": "grouping", "description": "for tests", "preset": "paper", "seeds": 2,
        "overrides": {"hidden_sizes": [16], "episodes": 4, "memory_size": 500, "test_trials": 1,
                      "test_episodes": 1, "eval_every": 0, "checkpoint_every": 0,
                      "env_kwargs": {"max_episode_steps": 60}},
        "variants": [{"label": "base", "set": {}}], "axes": {"gamma": [0.99]}, "findings": []}))
    spec = load_spec(spec_path)
    # no figures (about 1 s each here; nothing here reads them): an empty learning_curve.png
    monkeypatch.setattr("lunar_dqn.io.plots.learning_curve", lambda episodes, out, *args: Path(out).write_bytes(b""))
    # Ctrl-C (a real SIGINT, caught by the training loop) once each agent has logged 2 of its 4 episodes
    logged = RunLogs.episode
    ended: list[int] = []

    def episode(self: RunLogs, row: list, mean100: float) -> None:
        logged(self, row, mean100)
        ended.append(int(row[0]))
        if ended.count(0) >= 2 and ended.count(1) >= 2 and not hasattr(episode, "sent"):
            episode.sent = True
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(RunLogs, "episode", episode)
    first = runner.run_experiments([spec], tmp_path / "out", workers=1, population_size=2)
    monkeypatch.setattr(RunLogs, "episode", logged)
    assert first.interrupted and not first.trained
    left = [p.parent.parent for p in (tmp_path / "out" / runner.TMP).glob(f"*/{rundir.CHECKPOINT}")]
    assert len(left) == 1 and len(rundir.load_configs(left[0])) == 2  # the cut population of two
    again = runner.run_experiments([spec], tmp_path / "out", workers=1, population_size=1)
    assert not again.resumed and len(again.trained) == 2 and not (tmp_path / "out" / runner.TMP).exists()
    runner.run_experiments([spec], tmp_path / "whole", workers=1, population_size=1)
    from test_experiments_run import _assert_same_runs

    _assert_same_runs(tmp_path / "out", tmp_path / "whole", [r.id for r in spec.expand()])


@pytest.mark.parametrize("truncation", ["bootstrap", "terminal"])
def test_training_stores_each_episode_end_as_the_env_ended_it(tmp_path: Path, truncation: str):
    """A training whose episodes end both ways (a time limit of 90 steps; random landers crash
    before it or hover to it): the memory marks every episode's last step ended and no other, and
    ``done`` is termination, or with ``truncation: terminal`` every end."""
    from lunar_dqn.config import make_config
    from lunar_dqn.training.trainer import Trainer

    config = make_config("default", overrides=dict(env_steps=900, learning_starts=1000 - 64, memory_size=1000,
                                                   hidden_sizes=[8], eval_every=0, checkpoint_every=0,
                                                   test_trials=1, test_episodes=1, epsilon_min=1.0, n_step=1,
                                                   env_kwargs={"max_episode_steps": 90}, truncation=truncation,
                                                   num_envs=1, train_every=4, layer_norm=False, dueling=False))
    (tmp_path / "run").mkdir()  # the caller takes the run directory (rundir.claimed); here, a bare one
    trainer = Trainer([config], tmp_path / "run", fresh=True)
    ends: list[tuple[int, bool]] = []  # (env step, terminated) of every episode end
    step_of = trainer.envs.step

    def step(agents, actions):
        out = step_of(agents, actions)
        if out[2][0] or out[3][0]:
            ends.append((int(trainer.state.env_steps[0]), bool(out[2][0])))
        return out

    trainer.envs.step = step
    trainer.run(None)
    kinds = {terminated for _, terminated in ends}
    assert kinds == {True, False}, "the run must end episodes both ways"
    ended = np.zeros(900, bool)
    done = np.zeros(900, bool)
    for t, terminated in ends:
        ended[t] = True
        done[t] = terminated or truncation == "terminal"
    rows = np.arange(900) % trainer.memory.rows
    assert np.array_equal(trainer.memory.ended[0, rows], ended)
    assert np.array_equal(trainer.memory.done[0, rows], done)
