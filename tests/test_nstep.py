"""n-step returns against a hand computation: the stored transitions, the TD target, and the
guarantees (exact resume, one agent alone = in a population) with n_step > 1."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import sigint_at

import lunar_dqn
from lunar_dqn.config import Config
from lunar_dqn.learner import done_flags, td_targets
from lunar_dqn.train import Trainer


def test_n_step_target_discounts_the_bootstrap_by_gamma_to_the_horizon():
    reward, done, gamma = torch.tensor([[5.0, 1.0, 2.0]]), torch.tensor([[0.0, 0.0, 1.0]]), torch.tensor([[0.9]])
    next_q = torch.tensor([[[1.0, 4.0], [2.0, 0.0], [3.0, 3.0]]])
    horizon = torch.tensor([[3.0, 1.0, 2.0]])
    y = td_targets(reward, done, gamma, next_q, horizon=horizon)
    torch.testing.assert_close(y, torch.tensor([[5.0 + 0.9 ** 3 * 4.0, 1.0 + 0.9 * 2.0, 2.0]]))


# How the 5-step episode ends: (terminated, truncated, the config's truncation, the done it stores).
# A time limit under `truncation: bootstrap` ends the episode (the window is flushed with the
# rewards to its end) but is no terminal: the stored steps must keep bootstrapping from s_5.
ENDINGS = {"terminated": (True, False, "bootstrap", 1.0), "truncated_bootstrap": (False, True, "bootstrap", 0.0),
           "truncated_terminal": (False, True, "terminal", 1.0)}


@pytest.mark.parametrize("ending", list(ENDINGS))
def test_stored_transitions_sum_n_discounted_rewards_and_flush_at_the_episode_end(tiny: Config, tmp_path: Path,
                                                                                  ending: str):
    terminated, truncated, truncation, end_done = ENDINGS[ending]
    trainer = Trainer([tiny.replace(n_step=3, gamma=0.5, truncation=truncation)], tmp_path / "run", fresh=True)
    obs = [np.full((1, 8), float(t), dtype=np.float32) for t in range(6)]  # s_t = t everywhere
    rewards = [1.0, 2.0, 4.0, 8.0, 16.0]
    live = np.array([0])
    for t, r in enumerate(rewards):
        last = t == len(rewards) - 1  # the episode ends on its 5th step
        term, trunc = np.array([last and terminated]), np.array([last and truncated])
        trainer._store_n_step(live, obs[t], np.array([t % 4]), np.array([r], dtype=np.float32), obs[t + 1],
                              done_flags(term, trunc, truncation), term | trunc)
    count = int(trainer.memory.count[0])
    assert count == 5
    m = trainer.memory
    # by hand, γ = 0.5: from s_0: 1 + 0.5·2 + 0.25·4 = 3 (3 steps, then s_3); s_1: 2 + 2 + 2 = 6 (to s_4);
    # at the end, s_2: 4 + 4 + 4 = 12 to s_5, s_3: 8 + 8 = 16 (2 steps), s_4: 16 (1 step), each done
    # only if the ending is terminal
    assert m.reward[0, :count].tolist() == [3.0, 6.0, 12.0, 16.0, 16.0]
    assert m.horizon[0, :count].tolist() == [3.0, 3.0, 3.0, 2.0, 1.0]
    assert m.obs[0, :count, 0].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert m.next_obs[0, :count, 0].tolist() == [3.0, 4.0, 5.0, 5.0, 5.0]
    assert m.done[0, :count].tolist() == [0.0, 0.0, end_done, end_done, end_done]
    assert m.action[0, :count].tolist() == [0, 1, 2, 3, 0]
    assert not trainer.pending[0]
    trainer.lock.release()


def test_n_step_training_resumes_exactly_and_does_not_depend_on_the_population(tiny: Config, tmp_path: Path):
    config = tiny.replace(n_step=3)
    lunar_dqn.train(config, tmp_path / "full", seeds=2, workers=1)
    lunar_dqn.train(config.replace(seed=1), tmp_path / "alone")
    assert torch.equal(lunar_dqn.load(tmp_path / "alone").theta, lunar_dqn.load(tmp_path / "full", agent=1).theta)
    one_step = lunar_dqn.train(tiny.replace(n_step=1), tmp_path / "one-step", seeds=2, workers=1)
    assert not torch.equal(lunar_dqn.load(tmp_path / "full").theta, lunar_dqn.load(one_step.run_dir).theta)
    cut = lunar_dqn.train(config, tmp_path / "cut", seeds=2, workers=1, progress=sigint_at(3))
    assert cut.interrupted
    lunar_dqn.resume(tmp_path / "cut")
    assert torch.equal(lunar_dqn.load(tmp_path / "cut").theta, lunar_dqn.load(tmp_path / "full").theta)
