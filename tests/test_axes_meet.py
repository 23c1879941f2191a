"""Where two axes meet (issue 47): faults that show only when several agents with different γ
each step several envs, when the target period is not a multiple of the envs stepped a tick, or
in a flag that only a resume round-trips. Each test here was seen failing with its fault seeded."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import TINY, stop_at_evaluation

import lunar_dqn
from lunar_dqn.config import make_config
from lunar_dqn.core.memory import ReplayMemory
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint


@pytest.fixture(scope="module", autouse=True)
def _no_learning_curves():
    """The runs here leave no learning_curve.png (nothing reads it back)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr("lunar_dqn.io.plots.learning_curve", lambda *args, **kwargs: None)
        yield


# ---------------------------------------------------------------------------------------------
# γ per agent, with E envs per agent: ring k·E + e discounts with agent k's γ


def test_each_env_of_each_agent_discounts_its_n_step_returns_with_that_agents_gamma():
    gammas, e, n = [0.5, 0.9, 0.3], 2, 3
    memory = ReplayMemory(3, capacity=20, obs_dim=1, n_step=n, gammas=gammas, num_envs=e, seeds=[0, 1, 2],
                          batch_size=16)
    rings = np.arange(3 * e)
    for t in range(8):  # every ring: observation t, reward 10·ring + t + 1, no episode end
        reward = (10.0 * rings + t + 1).astype(np.float32)
        memory.add(rings, np.full((len(rings), 1), t, np.float32), np.zeros(len(rings), np.int64), reward,
                   np.full((len(rings), 1), t + 1, np.float32), np.zeros(len(rings), bool), np.zeros(len(rings), bool))
    batch = memory.sample(np.arange(4)[:, None] + np.zeros(3, np.int64)).batch  # 4 batches, every agent
    for k, gamma in enumerate(gammas):
        obs, got = batch["obs"][:, k, :, 0].numpy().ravel(), batch["reward"][:, k].numpy().ravel()
        # which of the agent's rings a window came from shows in its reward: 10·ring + t + 1
        seen = set()
        for t, r in zip(obs, got, strict=True):
            ring = [ring for ring in range(k * e, k * e + e)
                    if r == pytest.approx(sum(gamma ** i * (10 * ring + t + 1 + i) for i in range(n)), rel=1e-6)]
            assert len(ring) == 1, (k, t, r)
            seen.add(ring[0])
        assert seen == {k * e, k * e + 1}, "both envs of the agent were sampled"


def test_agents_with_different_gammas_and_several_envs_each_equal_themselves_alone(tmp_path: Path):
    base = dict(TINY, env_steps=900, num_envs=2, n_step=3, train_every=2, eval_every=0, compile="off",
                env_kwargs={"max_episode_steps": 60})
    configs = [make_config("default", overrides={**base, "seed": s, "gamma": g}) for s, g in ((0, 0.9), (1, 0.5))]
    lunar_dqn.train(configs, tmp_path / "population", workers=1)
    for k, config in enumerate(configs):
        lunar_dqn.train(config, tmp_path / f"alone{k}", workers=1)
        assert torch.equal(lunar_dqn.load(tmp_path / f"alone{k}").theta,
                           lunar_dqn.load(tmp_path / "population", agent=k).theta), k


# ---------------------------------------------------------------------------------------------
# a target period that E does not divide: a multiple crossed inside a tick syncs at that tick


@pytest.mark.parametrize(("budget", "synced"), [(621, True), (627, False)])
def test_a_target_sync_due_inside_a_tick_happens_at_the_end_of_that_tick(tmp_path: Path, budget: int, synced: bool):
    """Three envs a tick, a target period of 10, a gradient step every env step: the tick from 618
    to 621 crosses 620, so the run's last tick syncs and its target equals its weights; a run
    to 627 last synced at 620 and learned after, so they differ (the test can tell both ways)."""
    config = make_config("default", overrides=dict(TINY, num_envs=3, train_every=1, gradient_steps=1,
                                                   target_update=10, target_tau=1.0, env_steps=budget,
                                                   eval_every=0, compile="off"))
    result = lunar_dqn.train(config, tmp_path / "run", workers=1)
    assert result.env_steps == [budget]
    tensors, _ = load_checkpoint(tmp_path / "run" / rundir.CHECKPOINT)
    assert torch.equal(tensors["target"], tensors["theta"]) is synced


# ---------------------------------------------------------------------------------------------
# a diverged agent stays diverged after a resume


def test_an_agent_that_diverged_before_a_cut_is_still_diverged_and_untested_after_resume(tmp_path: Path):
    tiny = make_config("default", overrides=dict(TINY, eval_every=700, compile="off"))
    tiny = tiny.replace(loss="mse", max_grad_norm=0, target_update=0)  # the paper's learner
    configs = [tiny, tiny.replace(seed=1, learning_rate=0.1)]  # agent 1 diverges by env step ~2,050
    whole = lunar_dqn.train(configs, tmp_path / "whole", workers=1)
    assert whole.diverged == [False, True]
    cut = lunar_dqn.train(configs, tmp_path / "cut", workers=1, on_evaluation=stop_at_evaluation(3))  # at 2,100
    assert cut.interrupted and cut.diverged == [False, True]
    resumed = lunar_dqn.resume(tmp_path / "cut")
    assert resumed.diverged == [False, True]
    assert resumed.tests[1] is None and resumed.tests[0] == whole.tests[0]
    agents = rundir.read_test(tmp_path / "cut")["agents"]
    assert [a["diverged"] for a in agents] == [False, True] and "rewards" not in agents[1]
    assert agents == rundir.read_test(tmp_path / "whole")["agents"]
