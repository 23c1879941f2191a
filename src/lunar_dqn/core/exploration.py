"""ε-greedy exploration for K agents at once: ε schedules of their own counters and the two random
streams that act on them (no hidden state)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from lunar_dqn.core import rng


@dataclass(frozen=True, eq=False)
class EpsilonSchedule:
    """ε for each agent as a pure function of its finished episodes and its env steps.

    * ``per_episode``: ε = max(ε_min, ε_start · ε_decay^episodes) — the paper's code.
    * ``per_step``:    ε = max(ε_min, ε_start · ε_decay^steps) — the paper's text.
    * ``linear``:      from ε_start to ε_min over ``horizon``, counted in episodes where
      ``by_episodes``, else in env steps, then ε_min (the builder,
      :func:`lunar_dqn.training.population.epsilon_schedule`, sets the horizon: ``epsilon_steps`` env steps,
      or ``epsilon_fraction`` of the budget in its own unit).

    Every array is ``(K,)``, one value per agent.
    """

    kind: str
    start: np.ndarray
    min: np.ndarray
    decay: np.ndarray
    by_episodes: np.ndarray  # bool: the linear horizon counts episodes
    horizon: np.ndarray      # in episodes or env steps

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
    :mod:`lunar_dqn.core.rng`, read in blocks of counters)."""

    def __init__(self, schedule: EpsilonSchedule, seeds: np.ndarray, n_actions: int):
        """``seeds`` ``(K,)``: the agents' seeds, which key their two streams."""
        self.schedule = schedule
        seeds = np.asarray(seeds, dtype=np.int64)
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
