"""ε-greedy exploration for K agents at once: ε schedules of their own counters and the two random
streams that act on them (no hidden state)."""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from lunar_dqn import rng
from lunar_dqn.config import Config


class EpsilonSchedule:
    """ε for each agent as a pure function of its finished episodes and its env steps.

    * ``per_episode``: ε = max(ε_min, ε_start · ε_decay^episodes) — the paper's code.
    * ``per_step``:    ε = max(ε_min, ε_start · ε_decay^steps) — the paper's text.
    * ``linear``:      from ε_start to ε_min over ``epsilon_steps`` env steps, or where that is
      null over ``epsilon_fraction`` of the budget (measured in the budget's own unit, episodes
      or env steps), then ε_min. In env steps, a larger budget (a cap) leaves the schedule as it is.
    """

    def __init__(self, configs: Sequence[Config]):
        self.kind = configs[0].epsilon_schedule
        self.start = np.array([c.epsilon_start for c in configs])
        self.min = np.array([c.epsilon_min for c in configs])
        self.decay = np.array([c.epsilon_decay for c in configs])
        # per agent: whether its horizon counts episodes (a fraction of a budget in episodes)
        self.by_episodes = np.array([c.epsilon_steps is None and c.budget[0] == "episodes" for c in configs])
        self.horizon = np.array([float(c.epsilon_steps) if c.epsilon_steps is not None
                                 else max(c.epsilon_fraction * c.budget[1], 1.0) for c in configs])

    def __call__(self, episodes: np.ndarray, steps: np.ndarray) -> np.ndarray:
        """ε ``(K,)`` given finished episodes ``(K,)`` and env steps taken ``(K,)``; or ``(K, E)``
        given ``(K, E)`` (or ``(K, 1)``) arrays, one per env of each agent."""
        shape = (-1,) + (1,) * (max(np.ndim(episodes), np.ndim(steps)) - 1)  # each agent's numbers per row
        start, low, decay = self.start.reshape(shape), self.min.reshape(shape), self.decay.reshape(shape)
        if self.kind == "per_episode":
            return np.maximum(low, start * decay ** episodes)
        if self.kind == "per_step":
            return np.maximum(low, start * decay ** steps)
        done = np.where(self.by_episodes.reshape(shape), episodes, steps)
        progress = done / self.horizon.reshape(shape)
        return start + (low - start) * np.minimum(progress, 1.0)


class Explorer:
    """ε-greedy over greedy actions: agent k's env step t explores when its EXPLORE_COIN draw at
    counter t is below ε, and then takes its EXPLORE_ACTION draw at t (both streams of
    :mod:`lunar_dqn.rng`, read in blocks of counters)."""

    def __init__(self, configs: Sequence[Config], n_actions: int):
        self.schedule = EpsilonSchedule(configs)
        seeds = np.array([c.seed for c in configs], dtype=np.int64)
        # (convert refers to no trainer: one in a reference cycle would keep its run's lock until
        # the garbage collector ran, after a refused resume too)
        self.coin = rng.Block(seeds, rng.EXPLORE_COIN, convert=rng.to_uniform)
        self.random_action = rng.Block(seeds, rng.EXPLORE_ACTION,
                                       convert=functools.partial(rng.to_integers, high=n_actions))

    def __call__(self, greedy: np.ndarray, episodes: np.ndarray, counters: np.ndarray) -> tuple[np.ndarray,
                                                                                                  np.ndarray]:
        """(actions, ε), both ``(K, E)``, for the greedy actions ``(K, E)`` of agents with
        ``episodes`` ``(K,)`` finished, whose env steps are ``counters`` ``(K, E)``."""
        epsilon = np.broadcast_to(self.schedule(episodes[:, None], counters), counters.shape)  # per_episode: (K, 1)
        explore = self.coin(counters.T).T < epsilon
        return np.where(explore, self.random_action(counters.T).T, greedy), epsilon
