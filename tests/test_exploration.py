"""ε schedules: per episode (the paper's code), per step (its text), linear."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lunar_dqn.config import Config
from lunar_dqn.core import rng
from lunar_dqn.core.exploration import Explorer
from lunar_dqn.training.population import epsilon_schedule


def test_per_episode_decays_once_per_episode_and_floors():
    c = Config(epsilon_schedule="per_episode", epsilon_start=1.0, epsilon_decay=0.5, epsilon_min=0.1)
    eps = epsilon_schedule([c])
    assert eps(np.array([0]), np.array([500]))[0] == 1.0
    assert eps(np.array([2]), np.array([0]))[0] == 0.25
    assert eps(np.array([10]), np.array([0]))[0] == 0.1


def test_per_step_decays_every_transition():
    # every env step, whatever the episodes, down to a floor above 0 (where a dropped floor shows)
    c = Config(epsilon_schedule="per_step", epsilon_start=0.8, epsilon_decay=0.9, epsilon_min=0.2)
    eps = epsilon_schedule([c, c, c, c, c])
    steps = np.array([0, 1, 3, 13, 500])  # 0.8 * 0.9**13 = 0.203 > 0.2 > 0.8 * 0.9**14
    np.testing.assert_allclose(eps(np.array([7, 0, 2, 0, 1]), steps), [0.8, 0.72, 0.8 * 0.9**3, 0.8 * 0.9**13, 0.2])


def test_linear_over_a_fraction_of_the_budget():
    c = Config(epsilon_schedule="linear", epsilon_start=1.0, epsilon_min=0.1, epsilon_fraction=0.5, env_steps=1000,
               epsilon_steps=None)
    eps = epsilon_schedule([c])
    np.testing.assert_allclose(eps(np.zeros(4), np.array([0, 250, 500, 900])), [1.0, 0.55, 0.1, 0.1])
    e = Config(epsilon_schedule="linear", epsilon_start=1.0, epsilon_min=0.0, epsilon_fraction=0.1,
               episodes=100, env_steps=None, epsilon_steps=None)
    assert epsilon_schedule([e])(np.array([5]), np.array([10**6]))[0] == pytest.approx(0.5)


def test_each_agent_has_its_own_parameters():
    a = Config(epsilon_schedule="per_episode", epsilon_decay=0.5, epsilon_min=0.0)
    b = a.replace(epsilon_decay=0.9, epsilon_start=0.5)
    np.testing.assert_allclose(epsilon_schedule([a, b])(np.array([1, 1]), np.array([0, 0])), [0.5, 0.45])


@pytest.mark.parametrize("kind", ["per_episode", "per_step", "linear"])
def test_every_agent_follows_its_own_schedule_in_a_population_whose_agents_differ(kind: str):
    """Each agent's ε, at points where agents' parameters give different values, equals the same
    agent's ε alone: start, floor, decay, fraction and budget are all per agent."""
    base = Config(epsilon_schedule=kind, env_steps=1000, epsilon_steps=None)
    agents = [base, base.replace(seed=1, epsilon_start=0.5, epsilon_min=0.2, epsilon_decay=0.9, env_steps=10_000,
                                 epsilon_fraction=0.5),
              base.replace(seed=2, epsilon_start=0.9, epsilon_min=0.05, epsilon_decay=0.99, env_steps=3000,
                           epsilon_fraction=0.3)]
    together = epsilon_schedule(agents)
    for episodes, steps in [(0, 0), (3, 100), (20, 500), (60, 900), (400, 2000), (900, 9000)]:
        e, s = np.full(3, episodes), np.full(3, steps)
        alone = [epsilon_schedule([a])(e[:1], s[:1])[0] for a in agents]
        np.testing.assert_array_equal(together(e, s), alone)


def test_the_linear_horizon_is_each_agents_own_budget():
    # issue 30: budgets of 1,000 and 10,000 steps: at step 500 the first agent is at its floor, the
    # second a tenth of the way down
    a = Config(epsilon_schedule="linear", epsilon_start=1.0, epsilon_min=0.0, epsilon_fraction=0.5, env_steps=1000,
               epsilon_steps=None)
    eps = epsilon_schedule([a, a.replace(env_steps=10_000)])
    np.testing.assert_allclose(eps(np.array([10, 10]), np.array([500, 500])), [0.0, 0.9])
    b = a.replace(episodes=40, env_steps=None)  # a budget in episodes: the horizon in episodes
    eps = epsilon_schedule([b, b.replace(episodes=400)])
    np.testing.assert_allclose(eps(np.array([20, 20]), np.array([500, 500])), [0.0, 0.9])


def test_a_linear_schedule_of_epsilon_steps_ignores_the_budget():
    c = Config(epsilon_schedule="linear", epsilon_start=1.0, epsilon_min=0.0, epsilon_steps=100, env_steps=1000)
    eps = epsilon_schedule([c, c.replace(episodes=40, env_steps=None)])  # env steps even where the budget is episodes
    np.testing.assert_allclose(eps(np.array([30, 30]), np.array([50, 50])), [0.5, 0.5])


def test_a_linear_horizon_under_one_step_reaches_the_floor_after_one_step():
    c = Config(epsilon_schedule="linear", epsilon_start=1.0, epsilon_min=0.2, epsilon_fraction=0.001, env_steps=500,
               epsilon_steps=None)  # 0.5 env steps: at least 1
    np.testing.assert_allclose(epsilon_schedule([c])(np.zeros(3), np.array([0, 1, 2])), [1.0, 0.2, 0.2])


def _agents(kind: str) -> list[Config]:
    """Three agents whose ε differ: seed, start, floor, decay and horizon each their own."""
    base = Config(epsilon_schedule=kind, epsilon_start=0.8, epsilon_min=0.3, epsilon_decay=0.95, epsilon_steps=None,
                  env_steps=400)
    return [base, base.replace(seed=11, epsilon_start=0.6, epsilon_min=0.1, epsilon_decay=0.99, env_steps=4000),
            base.replace(seed=12, epsilon_start=1.0, epsilon_min=0.5, epsilon_decay=0.9, episodes=30, env_steps=None)]


@pytest.mark.parametrize("kind", ["per_episode", "per_step", "linear"])
def test_each_env_of_each_agent_has_its_own_epsilon_given_k_by_e_counters(kind: str):
    agents = _agents(kind)
    episodes, steps = np.array([3, 10, 25]), np.array([[0, 7, 70, 300], [5, 9, 400, 3999], [1, 2, 3, 30]])
    together = np.broadcast_to(epsilon_schedule(agents)(episodes[:, None], steps), steps.shape)  # per_episode: (K, 1)
    alone = [[epsilon_schedule([a])(episodes[k:k + 1], steps[k, e:e + 1])[0] for e in range(4)]
             for k, a in enumerate(agents)]
    np.testing.assert_array_equal(together, alone)


@pytest.mark.parametrize("kind", ["per_episode", "per_step", "linear"])
def test_an_env_explores_where_its_coin_is_below_epsilon_and_then_takes_its_random_action(kind: str):
    """Agent k's env e at counter t: explore when uniform(seed_k, EXPLORE_COIN, t) < ε_k(t), and then
    act integers(4, seed_k, EXPLORE_ACTION, t); else the greedy action. ε as its schedule alone."""
    agents, n_actions = _agents(kind), 4
    episodes = np.array([3, 10, 25])
    counters = np.array([np.arange(60), np.arange(100, 160), np.arange(0, 600, 10)])
    greedy = np.full(counters.shape, -1)
    actions, epsilon = Explorer(epsilon_schedule(agents), [a.seed for a in agents], n_actions)(greedy, episodes,
                                                                                                counters)
    assert epsilon.shape == actions.shape == counters.shape  # one ε per env, per_episode too
    for k, agent in enumerate(agents):
        alone = epsilon_schedule([agent])(np.full(60, episodes[k]), counters[k])
        np.testing.assert_array_equal(epsilon[k], alone)
        explore = rng.uniform(agent.seed, rng.EXPLORE_COIN, counters[k]) < alone
        assert 0 < explore.sum() < 60  # both kinds of step are seen
        expected = np.where(explore, rng.integers(n_actions, agent.seed, rng.EXPLORE_ACTION, counters[k]), -1)
        np.testing.assert_array_equal(actions[k], expected)


def test_a_coin_exactly_at_epsilon_does_not_explore():
    coin = float(rng.uniform(3, rng.EXPLORE_COIN, 7))
    agent = Config(seed=3, epsilon_schedule="per_episode", epsilon_start=coin, epsilon_min=coin, epsilon_decay=1.0)
    actions, epsilon = Explorer(epsilon_schedule([agent]), [agent.seed], 4)(np.full((1, 1), -1), np.array([0]),
                                                                          np.array([[7]]))
    assert epsilon[0, 0] == coin and actions[0, 0] == -1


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
