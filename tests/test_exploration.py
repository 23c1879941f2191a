"""ε schedules: per episode (the paper's code), per step (its text), linear."""

from __future__ import annotations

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
    c = Config(epsilon_schedule="per_step", epsilon_start=0.8, epsilon_decay=0.9, epsilon_min=0.0)
    eps = EpsilonSchedule([c])
    assert eps(np.array([0]), np.array([3]))[0] == pytest.approx(0.8 * 0.9**3)


def test_linear_over_a_fraction_of_the_budget():
    c = Config(epsilon_schedule="linear", epsilon_start=1.0, epsilon_min=0.1, epsilon_fraction=0.5, env_steps=1000)
    eps = EpsilonSchedule([c])
    np.testing.assert_allclose(eps(np.zeros(4), np.array([0, 250, 500, 900])), [1.0, 0.55, 0.1, 0.1])
    e = Config(epsilon_schedule="linear", epsilon_start=1.0, epsilon_min=0.0, epsilon_fraction=0.1,
               episodes=100, env_steps=None)
    assert EpsilonSchedule([e])(np.array([5]), np.array([10**6]))[0] == pytest.approx(0.5)


def test_each_agent_has_its_own_parameters():
    a = Config(epsilon_schedule="per_episode", epsilon_decay=0.5, epsilon_min=0.0)
    b = a.replace(epsilon_decay=0.9, epsilon_start=0.5)
    np.testing.assert_allclose(EpsilonSchedule([a, b])(np.array([1, 1]), np.array([0, 0])), [0.5, 0.45])
