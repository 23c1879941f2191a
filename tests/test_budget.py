"""The budget's bookkeeping (budget.Budget) and the slots a tick steps (trainer.live_slots)."""

from __future__ import annotations

import numpy as np

from lunar_dqn.budget import Budget
from lunar_dqn.config import make_config
from lunar_dqn.trainer import live_slots


def test_a_budget_in_env_steps_counts_each_agent_up_to_its_own_limit():
    configs = [make_config(overrides={"env_steps": n}) for n in (100, 300)]
    budget = Budget.of(configs)
    episodes, steps = np.array([7, 9]), np.array([150, 60])
    assert (budget.unit, budget.total) == ("step", 400)
    assert budget.done_units(episodes, steps) == 100 + 60  # agent 0 past its limit counts 100
    np.testing.assert_allclose(budget.fraction(episodes, steps), [1.5, 0.2])
    np.testing.assert_array_equal(budget.steps_left(steps), [-50, 240])


def test_a_budget_in_episodes_counts_episodes_and_leaves_env_steps_unlimited():
    configs = [make_config(overrides={"episodes": n, "env_steps": None}) for n in (10, 40)]
    budget = Budget.of(configs)
    episodes, steps = np.array([5, 50]), np.array([900, 100])
    assert (budget.unit, budget.total) == ("episode", 50)
    assert budget.done_units(episodes, steps) == 5 + 40
    np.testing.assert_allclose(budget.fraction(episodes, steps), [0.5, 1.25])
    assert budget.steps_left(steps) is None


def test_live_slots_step_every_env_of_an_active_agent_but_no_more_than_its_budget_has_left():
    active = np.array([True, False, True])
    # E = 3: agent 0 has 2 steps left (envs 0, 1), agent 1 is done, agent 2 steps all 3 envs
    np.testing.assert_array_equal(live_slots(active, 3, np.array([2, 5, 10])), [0, 1, 6, 7, 8])
    np.testing.assert_array_equal(live_slots(active, 3, None), [0, 1, 2, 6, 7, 8])
    np.testing.assert_array_equal(live_slots(active, 1, np.array([0, 0, 0])), [0, 2])  # E = 1: the tick's end stops it
