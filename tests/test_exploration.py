"""ε schedules: per episode (the paper's code), per step (its text), linear."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lunar_dqn.config import Config
from lunar_dqn.exploration import EpsilonSchedule


def test_per_episode_decays_once_per_episode_and_floors():
    c = Config(epsilon_schedule="per_episode", epsilon_start=1.0, epsilon_decay=0.5, epsilon_min=0.1)
    eps = EpsilonSchedule([c])
    assert eps(np.array([0]), np.array([500]))[0] == 1.0
    assert eps(np.array([2]), np.array([0]))[0] == 0.25
    assert eps(np.array([10]), np.array([0]))[0] == 0.1


def test_per_step_decays_every_transition():
    # every env step, whatever the episodes, down to a floor above 0 (where a dropped floor shows)
    c = Config(epsilon_schedule="per_step", epsilon_start=0.8, epsilon_decay=0.9, epsilon_min=0.2)
    eps = EpsilonSchedule([c, c, c, c, c])
    steps = np.array([0, 1, 3, 13, 500])  # 0.8 * 0.9**13 = 0.203 > 0.2 > 0.8 * 0.9**14
    np.testing.assert_allclose(eps(np.array([7, 0, 2, 0, 1]), steps), [0.8, 0.72, 0.8 * 0.9**3, 0.8 * 0.9**13, 0.2])


def test_linear_over_a_fraction_of_the_budget():
    c = Config(epsilon_schedule="linear", epsilon_start=1.0, epsilon_min=0.1, epsilon_fraction=0.5, env_steps=1000,
               epsilon_steps=None)
    eps = EpsilonSchedule([c])
    np.testing.assert_allclose(eps(np.zeros(4), np.array([0, 250, 500, 900])), [1.0, 0.55, 0.1, 0.1])
    e = Config(epsilon_schedule="linear", epsilon_start=1.0, epsilon_min=0.0, epsilon_fraction=0.1,
               episodes=100, env_steps=None, epsilon_steps=None)
    assert EpsilonSchedule([e])(np.array([5]), np.array([10**6]))[0] == pytest.approx(0.5)


def test_each_agent_has_its_own_parameters():
    a = Config(epsilon_schedule="per_episode", epsilon_decay=0.5, epsilon_min=0.0)
    b = a.replace(epsilon_decay=0.9, epsilon_start=0.5)
    np.testing.assert_allclose(EpsilonSchedule([a, b])(np.array([1, 1]), np.array([0, 0])), [0.5, 0.45])


@pytest.mark.parametrize("kind", ["per_episode", "per_step", "linear"])
def test_every_agent_follows_its_own_schedule_in_a_population_whose_agents_differ(kind: str):
    """Each agent's ε, at points where agents' parameters give different values, equals the same
    agent's ε alone: start, floor, decay, fraction and budget are all per agent."""
    base = Config(epsilon_schedule=kind, env_steps=1000, epsilon_steps=None)
    agents = [base, base.replace(seed=1, epsilon_start=0.5, epsilon_min=0.2, epsilon_decay=0.9, env_steps=10_000,
                                 epsilon_fraction=0.5),
              base.replace(seed=2, epsilon_start=0.9, epsilon_min=0.05, epsilon_decay=0.99, env_steps=3000,
                           epsilon_fraction=0.3)]
    together = EpsilonSchedule(agents)
    for episodes, steps in [(0, 0), (3, 100), (20, 500), (60, 900), (400, 2000), (900, 9000)]:
        e, s = np.full(3, episodes), np.full(3, steps)
        alone = [EpsilonSchedule([a])(e[:1], s[:1])[0] for a in agents]
        np.testing.assert_array_equal(together(e, s), alone)


def test_the_linear_horizon_is_each_agents_own_budget():
    # issue 30: budgets of 1,000 and 10,000 steps: at step 500 the first agent is at its floor, the
    # second a tenth of the way down
    a = Config(epsilon_schedule="linear", epsilon_start=1.0, epsilon_min=0.0, epsilon_fraction=0.5, env_steps=1000,
               epsilon_steps=None)
    eps = EpsilonSchedule([a, a.replace(env_steps=10_000)])
    np.testing.assert_allclose(eps(np.array([10, 10]), np.array([500, 500])), [0.0, 0.9])
    b = a.replace(episodes=40, env_steps=None)  # a budget in episodes: the horizon in episodes
    eps = EpsilonSchedule([b, b.replace(episodes=400)])
    np.testing.assert_allclose(eps(np.array([20, 20]), np.array([500, 500])), [0.0, 0.9])


def test_a_per_episode_schedule_trains_with_several_envs_and_logs_each_episodes_epsilon(tiny: Config, tmp_path: Path):
    """Each ended episode logs ε_start · ε_decay^(episodes ended before it), whatever env it ran in
    (ε of a per_episode schedule is one per agent, broadcast to its E envs)."""
    import lunar_dqn

    config = tiny.replace(epsilon_schedule="per_episode", epsilon_decay=0.9, epsilon_min=0.0, num_envs=4,
                          episodes=5, env_steps=None)
    lunar_dqn.train(config, tmp_path / "run", seeds=2, workers=1, progress=None)
    rows = np.genfromtxt(tmp_path / "run" / "episodes.csv", delimiter=",", names=True)
    assert len(rows) == 10 and rows["env"].max() > 0  # episodes of envs other than the first
    np.testing.assert_allclose(rows["epsilon"], 0.9 ** rows["episode"], rtol=1e-5)
