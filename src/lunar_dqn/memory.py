"""K replay memories (ring buffers) stacked into preallocated tensors.

Storage per agent: ``capacity`` transitions of (obs, action, reward, next_obs, done), where
``done`` is 1.0 when the target must not bootstrap (termination, or truncation under
``truncation: terminal``). With n-step returns (``n_step`` > 1) a transition also records its
``horizon`` m ≤ n: ``reward`` is then the discounted sum of m rewards and ``next_obs`` the
observation m steps later (m < n only where an episode ended). Each agent has its own write
position and fill count, and samples with its own counter-based random stream
(:mod:`lunar_dqn.rng`).
"""

from __future__ import annotations

import numpy as np
import torch

from lunar_dqn import rng

BUFFERS = ("obs", "action", "reward", "next_obs", "done")
HORIZON = "horizon"  # the extra buffer of n-step memories


class ReplayMemory:
    """Ring buffers for K agents: tensors ``(K, capacity, ...)``."""

    def __init__(self, num_agents: int, capacity: int, obs_dim: int, device: torch.device | str = "cpu",
                 n_step: int = 1):
        k, n = num_agents, capacity
        self.buffers = BUFFERS + ((HORIZON,) if n_step > 1 else ())
        self.capacity = capacity
        self.obs = torch.zeros(k, n, obs_dim, device=device)
        self.next_obs = torch.zeros(k, n, obs_dim, device=device)
        self.action = torch.zeros(k, n, dtype=torch.int64, device=device)
        self.reward = torch.zeros(k, n, device=device)
        self.done = torch.zeros(k, n, device=device)
        if n_step > 1:
            self.horizon = torch.zeros(k, n, device=device)
        self.pos = np.zeros(k, dtype=np.int64)    # next write index per agent
        self.count = np.zeros(k, dtype=np.int64)  # filled slots per agent
        self._rows = torch.arange(k, device=device)

    def add(self, agents: np.ndarray, obs: torch.Tensor, action: torch.Tensor, reward: torch.Tensor,
            next_obs: torch.Tensor, done: torch.Tensor, horizon: torch.Tensor | None = None) -> None:
        """Append one transition for each agent index in ``agents`` (shape ``(J,)``, no agent
        twice); the other arguments are ``(J, obs_dim)`` or ``(J,)``, on this memory's device
        (``horizon``: n-step memories only)."""
        rows = self._rows[torch.as_tensor(agents, device=self._rows.device)]
        cols = torch.as_tensor(self.pos[agents], device=self._rows.device)
        self.obs[rows, cols] = obs
        self.action[rows, cols] = action
        self.reward[rows, cols] = reward
        self.next_obs[rows, cols] = next_obs
        self.done[rows, cols] = done
        if horizon is not None:
            self.horizon[rows, cols] = horizon
        self.pos[agents] = (self.pos[agents] + 1) % self.capacity
        self.count[agents] = np.minimum(self.count[agents] + 1, self.capacity)

    def sample_indices(self, batch_size: int, seeds: np.ndarray, counters: np.ndarray) -> np.ndarray:
        """Indices ``(*counters.shape, batch_size)``, uniform with replacement over each agent's
        filled slots, drawn from (seed, counter) per agent; ``counters`` is ``(K,)``, or
        ``(G, K)`` for G batches at once. When an agent's memory holds exactly ``batch_size``
        transitions and is full (the paper's "no replay": the last 32 transitions), the batch is
        those transitions, each once."""
        filled = np.maximum(self.count, 1)
        idx = rng.integers(filled[:, None], seeds[:, None], rng.REPLAY, counters[..., None],
                           np.arange(batch_size))
        if batch_size == self.capacity:
            whole = self.count == self.capacity
            idx[..., whole, :] = np.arange(batch_size)
        return idx

    def sample(self, idx: np.ndarray) -> dict[str, torch.Tensor]:
        """Gather batches for indices ``(..., K, B)``: obs/next_obs ``(..., K, B, obs_dim)``,
        action/reward/done ``(..., K, B)``."""
        cols = torch.as_tensor(idx, device=self._rows.device)
        rows = self._rows[:, None]
        return {name: getattr(self, name)[rows, cols] for name in self.buffers}

    def state(self) -> tuple[dict[str, torch.Tensor], dict[str, list[int]]]:
        """Tensors and counters for a checkpoint."""
        return ({name: getattr(self, name) for name in self.buffers},
                {"pos": self.pos.tolist(), "count": self.count.tolist()})

    def load_state(self, tensors: dict[str, torch.Tensor], counters: dict[str, list[int]]) -> None:
        """Restore what :meth:`state` returned."""
        for name in self.buffers:
            getattr(self, name).copy_(tensors[name])
        self.pos = np.asarray(counters["pos"], dtype=np.int64)
        self.count = np.asarray(counters["count"], dtype=np.int64)
