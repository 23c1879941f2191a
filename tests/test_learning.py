"""A learning test that fails when learning breaks: CartPole-v1 in 10k steps, three seeds.

A random policy balances about 22 steps and an untrained greedy one about 10; after 10k steps
each of three seeds must hold the pole for over 100 steps on average over 10 greedy episodes
on unseen seeds. A sign error in the TD target, a wrong gather of the taken action, or an
optimizer that does not step all keep it below 40. The bars sit between the two, not at what one
CPU gives: the seeds' means were 150-200 on one Xeon and 225-260 on an AMD EPYC (another CPU's
rounding gives other runs); the untrained network held 10-22 steps.
"""

from __future__ import annotations

import numpy as np

import lunar_dqn
from lunar_dqn.core.stats import iqm


def test_cartpole_learns_within_10k_steps(tmp_path):
    config = lunar_dqn.make_config("default", overrides=dict(
        env_id="CartPole-v1", hidden_sizes=[64, 64], learning_rate=1e-3, batch_size=64, memory_size=20_000,
        learning_starts=1000, train_every=2, gradient_steps=1, target_update=250, env_steps=10_000,
        epsilon_fraction=0.5, epsilon_min=0.02, eval_every=0, test_trials=1, test_episodes=10,
        # the regime this test was sized on (the default before issue 44): one env, a plain network
        num_envs=1, layer_norm=False, dueling=False, n_step=3, eval_average=0.0, epsilon_steps=None))
    untrained = lunar_dqn.evaluate(_untrained(config, tmp_path), trials=1, episodes=10)[0]["mean"]
    result = lunar_dqn.train(config, tmp_path / "run", seeds=3, workers=1)
    means = np.array([t["mean"] for t in result.tests])
    assert untrained < 60, untrained
    assert means.min() > 100, means
    assert iqm(means) > 120, means


def _untrained(config, tmp_path):
    """The same network before any learning: a run with a budget too small to learn."""
    tiny = config.replace(env_steps=1, test_trials=1, test_episodes=1)
    lunar_dqn.train(tiny, tmp_path / "untrained")
    return lunar_dqn.load(tmp_path / "untrained")
