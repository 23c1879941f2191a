"""Trained agents as policies: the greedy actions of K agents' weights (loaded by
:func:`lunar_dqn.io.checkpoint.load`, tested by :func:`lunar_dqn.core.evaluate.evaluate`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import torch

from lunar_dqn.core.networks import Layout
from lunar_dqn.errors import ModelFileError

if TYPE_CHECKING:
    from lunar_dqn.config import Config


class Policy:
    """The greedy policies of K trained agents (K = 1 for a single run).

    ``policy(obs)`` gives the greedy action (an int) for one observation ``(obs_dim,)``, when the
    policy holds one agent; ``policy.q_values(obs)`` gives Q-values ``(B, A)`` for a batch
    ``(B, obs_dim)`` (one agent) or ``(K, B, A)`` for ``(K, B, obs_dim)``.

    The one forward over θ that acts: training's greedy actions (:meth:`greedy`, on the learner's
    live weights: ``theta`` is viewed, not copied), the periodic evaluations, the test, ``watch``
    and the model file's users (:meth:`batched_q`).
    """

    def __init__(self, theta: torch.Tensor, layout: Layout, configs: Sequence[Config]):
        """``theta`` ``(K, P)`` in ``layout``; ``configs`` ``(K,)`` are the agents' as the model file
        holds them (what :func:`evaluate` and ``record`` read their env from)."""
        self.theta = theta.detach().float()
        self.layout = layout
        self.configs = list(configs)
        self._layers = self.layout.unpack(self.theta)  # views of theta: they follow in-place updates

    @property
    def num_agents(self) -> int:
        return self.theta.shape[0]

    @property
    def config(self) -> Config:
        """The config of the first (or only) agent."""
        return self.configs[0]

    def agent(self, k: int) -> Policy:
        """The policy of agent ``k`` alone."""
        if not 0 <= k < self.num_agents:
            raise ModelFileError(f"agent {k} does not exist: this model holds agents 0..{self.num_agents - 1}")
        return Policy(self.theta[k:k + 1], self.layout, [self.configs[k]])

    def batched_q(self, obs: torch.Tensor) -> torch.Tensor:
        """Q-values ``(K, B, A)`` for ``obs`` ``(K, B, obs_dim)`` (a tensor)."""
        with torch.no_grad():
            return self.layout.forward(self._layers, obs.to(self.theta.dtype))

    def greedy(self, obs: np.ndarray) -> np.ndarray:
        """Greedy actions ``(K, B)`` for ``obs`` ``(K, B, obs_dim)`` float32 (NumPy): the forward,
        then NumPy's argmax (the first maximum, as torch's). Fewer torch calls than
        ``batched_q(...).argmax(...)``: 30 against 50 µs at K = 1 (docs/benchmarks.md, tick);
        the weights carry no autograd graph, so no ``no_grad`` is needed."""
        x = torch.from_numpy(obs)
        if self.theta.device.type == "cpu":
            return self.layout.forward(self._layers, x).numpy().argmax(axis=2)
        return self.layout.forward(self._layers, x.to(self.theta.device)).cpu().numpy().argmax(axis=2)

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q-values: ``(B, obs_dim)`` → ``(B, A)`` for one agent, ``(K, B, obs_dim)`` → ``(K, B, A)``."""
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        if x.ndim == 2:
            self._need_one()
            return self.batched_q(x.unsqueeze(0))[0].numpy()
        return self.batched_q(x).numpy()

    def __call__(self, obs: np.ndarray) -> int:
        """The greedy action for one observation ``(obs_dim,)``."""
        self._need_one()
        return int(self.q_values(np.asarray(obs, dtype=np.float32).reshape(1, -1))[0].argmax())

    def _need_one(self) -> None:
        if self.num_agents != 1:
            raise ModelFileError(f"this model holds {self.num_agents} agents; pick one with "
                                 "policy.agent(k) or load(path, agent=k)")
