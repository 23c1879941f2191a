"""The budget's bookkeeping (budget.Budget), the learning phases a tick is due for (budget.Phases)
and the slots a tick steps (trainer.live_slots)."""

from __future__ import annotations

import numpy as np

from lunar_dqn.config import make_config
from lunar_dqn.training.population import budget_of, phases_of
from lunar_dqn.training.trainer import live_slots


def test_a_budget_in_env_steps_counts_each_agent_up_to_its_own_limit():
    configs = [make_config(overrides={"env_steps": n}) for n in (100, 300)]
    budget = budget_of(configs)
    episodes, steps = np.array([7, 9]), np.array([150, 60])
    assert (budget.unit, budget.total) == ("step", 400)
    assert budget.done_units(episodes, steps) == 100 + 60  # agent 0 past its limit counts 100
    np.testing.assert_allclose(budget.fraction(episodes, steps), [1.5, 0.2])
    np.testing.assert_array_equal(budget.steps_left(steps), [-50, 240])


def test_a_budget_in_episodes_counts_episodes_and_leaves_env_steps_unlimited():
    configs = [make_config(overrides={"episodes": n, "env_steps": None}) for n in (10, 40)]
    budget = budget_of(configs)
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


def test_phases_give_each_agent_its_gradient_steps_for_every_period_its_env_steps_crossed():
    configs = [make_config(overrides={"train_every": t, "gradient_steps": g, "learning_starts": 100, "batch_size": 32})
               for t, g in ((4, 3), (8, 1), (16, 2))]
    phases = phases_of(configs)
    before, after = np.array([100, 100, 100]), np.array([108, 108, 108])  # a tick of E = 8 env steps
    active, stored = np.array([True, True, True]), np.array([500, 500, 500])
    mask = phases.due(after, before, active, stored)
    # agent 0 crossed 104 and 108 (2 phases x 3 steps), agent 1 crossed 104 (1 x 1), agent 2 none (112 is next)
    np.testing.assert_array_equal(mask.sum(axis=0), [6, 1, 0])
    assert mask.shape == (6, 3) and mask[:, 0].all() and mask[0, 1] and not mask[1:, 1].any()


def test_phases_wait_for_learning_starts_a_full_batch_and_an_active_agent():
    configs = [make_config(overrides={"train_every": 4, "gradient_steps": 1, "learning_starts": 100, "batch_size": 32})
               for _ in range(3)]
    phases = phases_of(configs)
    before, after = np.array([96, 100, 100]), np.array([100, 104, 104])
    # agent 0 reaches learning_starts exactly; agent 1 holds 31 rows < one batch; agent 2 is done
    mask = phases.due(after, before, np.array([True, True, False]), np.array([100, 31, 500]))
    np.testing.assert_array_equal(mask, [[True, False, False]])
    assert phases.due(np.array([99, 99, 99]), np.array([95, 95, 95]), np.ones(3, bool), np.full(3, 500)) is None
    assert phases.due(np.array([101, 101, 101]), np.array([100, 100, 100]), np.ones(3, bool), np.full(3, 500)) is None


def test_an_agent_alone_has_the_budget_of_its_own_kind():
    for overrides, unit, limit in (({"env_steps": 300}, "step", 300),
                                   ({"episodes": 12, "env_steps": None}, "episode", 12)):
        budget = budget_of([make_config(overrides=overrides)])
        assert (budget.unit, budget.total, budget.limit.tolist()) == (unit, limit, [limit])


def test_a_memory_holding_exactly_one_batch_learns():
    config = make_config(overrides={"learning_starts": 64, "batch_size": 64, "train_every": 1, "gradient_steps": 1})
    phases = phases_of([config])
    due = phases.due(np.array([64]), np.array([63]), np.array([True]), np.array([64]))
    assert due is not None and due.tolist() == [[True]]
    assert phases.due(np.array([64]), np.array([63]), np.array([True]), np.array([63])) is None


def test_a_tick_that_crosses_a_period_takes_that_phase_whole():
    config = make_config(overrides={"learning_starts": 64, "train_every": 4, "gradient_steps": 2})
    phases = phases_of([config])
    assert phases.due(np.array([66]), np.array([63]), np.array([True]), np.array([100])).tolist() == [[True], [True]]
    assert phases.due(np.array([67]), np.array([64]), np.array([True]), np.array([100])) is None  # 64 was before
