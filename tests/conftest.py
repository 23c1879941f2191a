"""Shared fixtures: a tiny, fast config for end-to-end training tests."""

from __future__ import annotations

import pytest
import torch

from lunar_dqn.config import Config, make_config

torch.set_num_threads(1)

TINY = dict(hidden_sizes=[32, 32], env_steps=2500, learning_starts=200, memory_size=2000, batch_size=32,
            test_trials=1, test_episodes=3, eval_every=1000, eval_episodes=2, checkpoint_every=4,
            epsilon_fraction=0.3, target_update=100, gradient_steps=2, epsilon_min=0.05)


@pytest.fixture
def tiny() -> Config:
    """A LunarLander config that trains in a few seconds (it learns nothing useful)."""
    return make_config("default", overrides=dict(TINY))
