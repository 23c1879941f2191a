"""Prioritized experience replay (Schaul et al. 2016, the proportional variant): transitions
sampled with probability P(i) = p_iᵅ / Σ_j p_jᵅ, p_i = |δ_i| + ε (δ: its TD error at its last
gradient step; a new transition gets the agent's largest p so far, 1 at the start), and each
sample weighted by w_i = (N·P(i))^−β ÷ the batch's largest w (N: the transitions held), β
annealed linearly from ``priority_beta`` to 1 over the agent's budget.

One :class:`SumTree` of pᵅ per agent over its E rings' slots (leaf ``e·⌈capacity/E⌉ + slot``),
in NumPy. A batch is stratified as Dopamine's and Tianshou's are: value b of B is drawn
uniformly in the b-th of B equal parts of the tree's total, from the agent's REPLAY stream at
the same counter a uniform memory would use, so a run is a pure function of its config, an agent
samples the same alone as in a population, and resume is exact (the tree and the largest p are
part of the memory's state). The G batches of one tick are drawn before any of their TD errors
come back, as the uniform memory draws them all at once.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from lunar_dqn.core import rng
from lunar_dqn.core.memory import ARRAYS, ReplayMemory, Sample

SCALAR_SET = 8  # SumTree.set walks up leaf by leaf in Python for this many leaves or fewer


class SumTree:
    """K binary trees of ``leaves`` non-negative values each: ``tree`` ``(K, 2·P)`` float64, P
    the power of two ≥ ``leaves``, node i's children 2i and 2i + 1, leaf j at P + j, the total
    at node 1. Every inner node is recomputed from its children (never updated by differences),
    so sums do not drift."""

    def __init__(self, num_agents: int, leaves: int):
        self.size = 1 << max(0, (leaves - 1).bit_length())
        self.depth = self.size.bit_length() - 1
        self.tree = np.zeros((num_agents, 2 * self.size), np.float64)
        self._rows = np.arange(num_agents)[:, None] * (2 * self.size)  # flat offset of each agent's tree

    @property
    def total(self) -> np.ndarray:
        """Σ of each agent's leaves ``(K,)``."""
        return self.tree[:, 1]

    def leaf(self, agents: np.ndarray, leaves: np.ndarray) -> np.ndarray:
        """The values at ``leaves`` of ``agents`` (broadcast together)."""
        return self.tree[agents, self.size + leaves]

    def set(self, agents: np.ndarray, leaves: np.ndarray, values: np.ndarray) -> None:
        """Leaf ``leaves[i]`` of agent ``agents[i]`` ← ``values[i]`` (all ``(N,)``; where a leaf is
        given twice, the later value), then their ancestors up to the root."""
        flat = self.tree.reshape(-1)
        if len(leaves) <= SCALAR_SET:  # a tick's few new transitions: NumPy's per-call cost dominates
            for base, node, value in zip((self._rows[agents, 0]).tolist(), (self.size + leaves).tolist(),
                                         np.asarray(values, np.float64).tolist(), strict=True):
                flat[base + node] = value
                while node > 1:
                    node >>= 1
                    flat[base + node] = flat[base + 2 * node] + flat[base + 2 * node + 1]
            return
        base = self._rows[agents, 0]
        node = self.size + leaves
        flat[base + node] = values
        for _ in range(self.depth):  # one level at a time: a node's children are final before it
            node = node >> 1
            flat[base + node] = flat[base + 2 * node] + flat[base + 2 * node + 1]

    def find(self, values: np.ndarray) -> np.ndarray:
        """For prefix sums ``values`` ``(..., K, B)`` (agent k's in ``[0, total[k])``), the leaf
        whose span of the agent's running sum holds each one ``(..., K, B)``; never a leaf of
        value 0 (a sum's rounding that lands on one moves to the nearest non-zero leaf before it),
        unless the agent's tree is all zeros (then leaf 0)."""
        flat = self.tree.reshape(-1)
        base = np.broadcast_to(self._rows, values.shape)
        node = np.ones(values.shape, np.int64)
        v = values.copy()
        for _ in range(self.depth):
            left = flat[base + 2 * node]
            right = v >= left
            v = np.where(right, v - left, v)
            node = 2 * node + right
        leaf = node - self.size
        empty = flat[base + node] <= 0
        if empty.any():  # rare: pick the last positive leaf before it (the first, if none is)
            agents = np.broadcast_to(np.arange(self.tree.shape[0])[:, None], values.shape)
            for pos in zip(*np.nonzero(empty), strict=True):
                positive = np.flatnonzero(self.tree[agents[pos], self.size:] > 0)
                before = positive[positive < leaf[pos]]
                leaf[pos] = before[-1] if len(before) else positive[0] if len(positive) else 0
        return leaf


class PrioritizedMemory(ReplayMemory):
    """A :class:`~lunar_dqn.core.memory.ReplayMemory` that samples by priority and weights its samples
    (see the module's docstring): ``alpha`` α, ``beta`` β at the start, ``eps`` ε. The rest as
    :class:`~lunar_dqn.core.memory.ReplayMemory`; ``seeds`` and ``batch_size`` are required."""

    weighted = True
    arrays = (*ARRAYS, "priority")

    def __init__(self, num_agents: int, capacity: int, obs_dim: int, device: torch.device | str = "cpu",
                 n_step: int = 1, gammas: Sequence[float] | None = None, num_envs: int = 1,
                 seeds: Sequence[int] | None = None, batch_size: int | None = None,
                 alpha: float = 0.6, beta: float = 0.4, eps: float = 1e-6):
        super().__init__(num_agents, capacity, obs_dim, device, n_step, gammas, num_envs, seeds, batch_size)
        self.alpha, self.beta, self.eps = alpha, beta, eps
        self.sums = SumTree(num_agents, num_envs * self.ring_capacity)
        self.max_priority = np.ones(num_agents)  # the largest |δ| + ε so far, per agent

    def add(self, agents: np.ndarray, obs: np.ndarray, action: np.ndarray, reward: np.ndarray,
            next_obs: np.ndarray, done: np.ndarray, ended: np.ndarray) -> None:
        """:meth:`ReplayMemory.add`, then the transitions it completed (their n-step window is
        whole: up to n of a ring at an episode's end) enter the tree at their agent's largest
        priority, in the slot they take (a full ring's oldest transition's)."""
        before = self.completed[agents]
        super().add(agents, obs, action, reward, next_obs, done, ended)
        new = self.completed[agents] - before               # (J,) 0 … n
        if not new.any():
            return
        j = np.arange(int(new.max()))
        take = j < new[:, None]                              # (J, n)
        t = (before[:, None] + j)[take]                      # the transitions completed now
        ring = np.broadcast_to(agents[:, None], take.shape)[take]
        agent = ring // self.num_envs
        leaf = (ring % self.num_envs) * self.ring_capacity + t % self.ring_capacity
        self.sums.set(agent, leaf, self.max_priority[agent] ** self.alpha)

    def sample(self, counters: np.ndarray, fraction: np.ndarray | None = None) -> Sample:
        """G batches by priority (stratified: the b-th of B draws falls in the b-th of B equal parts
        of the total), counter ``counters[g, k]`` ``(G, K)`` of the REPLAY stream, with their
        importance weights at β = β₀ + (1 − β₀)·``fraction`` ``(K,)`` (β₀ where None)."""
        if self.stream is None:
            raise ValueError("this memory was built without seeds and batch_size: it has no stream to sample with")
        u = rng.to_uniform(self.stream(counters))                                # (G, K, B) in [0, 1)
        b = u.shape[-1]
        total = self.sums.total[:, None]                                         # (K, 1)
        leaf = self.sums.find((np.arange(b) + u) / b * total)
        agent = self._agents[:, None]
        ring = agent * self.num_envs + leaf // self.ring_capacity
        batch = self._gather(ring, leaf % self.ring_capacity)
        beta = self.beta if fraction is None else self.beta + (1.0 - self.beta) * np.clip(fraction, 0.0, 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):  # an empty memory's agent: weights of 1
            probability = self.sums.leaf(agent, leaf) / total
            weights = (np.maximum(self.count, 1)[:, None] * probability) ** -np.asarray(beta).reshape(-1, 1)
            weights = weights / weights.max(axis=-1, keepdims=True)
        weights = np.where(np.isfinite(weights), weights, 1.0).astype(np.float32)
        batch["weight"] = torch.from_numpy(weights).to(self.device)
        return Sample(batch, leaf, weights)

    def update(self, indices: np.ndarray, td_errors: np.ndarray, mask: np.ndarray) -> None:
        """New priorities |δ| + ε for the leaves ``indices`` ``(G, K, B)`` of a :meth:`sample`, from
        their TD errors ``(G, K, B)`` where ``mask`` ``(G, K)`` (steps in order: a leaf drawn in
        two steps keeps the later one's); each agent's largest priority goes up with them."""
        take = np.broadcast_to(mask[..., None], indices.shape) & np.isfinite(td_errors)
        if not take.any():
            return
        priority = np.abs(td_errors[take]) + self.eps
        agent = np.broadcast_to(self._agents[:, None], indices.shape)[take]
        self.sums.set(agent, indices[take], priority ** self.alpha)
        np.maximum.at(self.max_priority, agent, priority)

    def state(self) -> tuple[dict[str, torch.Tensor], dict[str, object]]:
        """:meth:`ReplayMemory.state` with the trees (``priority`` ``(K, 2·P)``) and largest priorities."""
        tensors, counters = super().state()
        tensors["priority"] = torch.from_numpy(self.sums.tree)
        counters["max_priority"] = self.max_priority.tolist()
        return tensors, counters

    def load_state(self, tensors: dict[str, torch.Tensor], counters: dict[str, object]) -> None:
        """Restore what :meth:`state` returned."""
        super().load_state(tensors, counters)
        self.sums.tree[...] = tensors["priority"].numpy()
        self.max_priority = np.asarray(counters["max_priority"], np.float64)
