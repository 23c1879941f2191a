"""A population's budget (each agent's limit, in episodes or in env steps, and how much of it is
spent) and its learning phases (which gradient steps a tick's env steps are due for).

One place for what the trainer, its progress record and a sharded run's progress read off the
budget (``Config.budget``: ``("episodes", n)`` or ``("env_steps", n)``, one kind per population).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Budget:
    """``limit`` ``(K,)``: each agent's budget, in episodes when ``by_episodes``, else in env steps."""

    by_episodes: bool
    limit: np.ndarray

    @property
    def unit(self) -> str:
        """The unit of progress: "episode" or "step" (:class:`~lunar_dqn.training.progress.Progress`)."""
        return "episode" if self.by_episodes else "step"

    @property
    def total(self) -> int:
        """The whole population's budget, in its unit."""
        return int(self.limit.sum())

    def spent(self, episodes: np.ndarray, env_steps: np.ndarray) -> np.ndarray:
        """``(K,)``: each agent's budget spent so far, given its finished episodes and env steps ``(K,)``."""
        return np.asarray(episodes if self.by_episodes else env_steps)

    def fraction(self, episodes: np.ndarray, env_steps: np.ndarray) -> np.ndarray:
        """``(K,)``: the fraction of each agent's budget spent (the clock of the schedules over it)."""
        return self.spent(episodes, env_steps) / self.limit

    def done_units(self, episodes: Sequence[int] | np.ndarray, env_steps: Sequence[int] | np.ndarray) -> int:
        """The population's progress in its unit, each agent counted up to its own limit."""
        return int(np.minimum(self.spent(np.asarray(episodes), np.asarray(env_steps)), self.limit).sum())

    def steps_left(self, env_steps: np.ndarray) -> np.ndarray | None:
        """``(K,)``: the env steps each agent's budget has left; None for a budget in episodes."""
        return None if self.by_episodes else self.limit - env_steps


@dataclass(frozen=True, eq=False)
class Phases:
    """When each agent learns: a phase of ``gradient_steps`` ``(K,)`` every ``train_every`` ``(K,)``
    of its env steps, from ``learning_starts`` ``(K,)`` env steps on (the paper: once 64
    transitions were stored) and never before its memory holds one batch of ``batch_size`` rows
    (the paper's "no replay" keeps only 32)."""

    learning_starts: np.ndarray
    train_every: np.ndarray
    gradient_steps: np.ndarray
    batch_size: int

    def due(self, env_steps: np.ndarray, before: np.ndarray, active: np.ndarray,
            stored: np.ndarray) -> np.ndarray | None:
        """``(G, K)``: whether agent k takes gradient step g this tick, for the phases its env steps
        passed from ``before`` to ``env_steps`` ``(K,)`` (``active`` agents whose memory holds
        ``stored`` ``(K,)`` rows); None when no agent learns."""
        phases = env_steps // self.train_every - before // self.train_every  # (K,)
        due = active & (phases > 0)
        if not due.any():  # the cheap tests first: most ticks end here when train_every > E
            return None
        due &= (env_steps >= self.learning_starts) & (stored >= self.batch_size)
        if not due.any():
            return None
        wanted = self.gradient_steps * phases
        return due & (wanted > np.arange(int(wanted[due].max()))[:, None])
