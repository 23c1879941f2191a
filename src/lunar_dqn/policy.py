"""Trained agents as policies: load a model file (or a run directory) and act with it."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lunar_dqn import runtime
from lunar_dqn.checkpoint import load_model
from lunar_dqn.config import Config
from lunar_dqn.errors import ModelFileError
from lunar_dqn.evaluate import Evaluator, in_flight, run_test, validation_seeds
from lunar_dqn.model_files import PRETRAINED, model_path  # noqa: F401 (the API)
from lunar_dqn.networks import Layout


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


def load(path: str | Path, agent: int | None = None) -> Policy:
    """Load the policy in a run directory, a ``model.safetensors`` file, or ``"pretrained"`` (the
    lander shipped in the package). Weights only: loading never executes code. ``agent`` picks
    one agent of a population."""
    theta, sizes, configs = load_model(model_path(path))
    policy = Policy(theta, Layout(sizes, layer_norm=configs[0].layer_norm, dueling=configs[0].dueling), configs)
    return policy if agent is None else policy.agent(agent)


def evaluate(policy: Policy, trials: int = 10, episodes: int = 100, epsilon: float = 0.0,
             seed: int = 0, on_episode: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """The paper's test for every agent of ``policy``: ``trials`` × ``episodes`` episodes on
    fixed seeds no training ever draws, at exploration ``epsilon``. Returns one summary per agent
    (mean, std, trial_means, share_at_least_200, solved, solved_at, rewards, ...). ``on_episode``
    is called with (episodes finished, episodes in all, all agents) after each episode."""
    runtime.apply_threads()
    first = policy.config
    evaluator = Evaluator(first.env_id, first.env_kwargs, policy.num_agents, in_flight(episodes))
    try:
        results = run_test(evaluator, policy.batched_q, trials, episodes, epsilon, seed, on_episode=on_episode)
    finally:
        evaluator.close()
    return [r for r in results if r is not None]


def validate(policy: Policy, episodes: int = 500) -> np.ndarray:
    """Greedy mean reward ``(K,)`` of every agent over ``episodes`` validation episodes: seeds
    disjoint from training, the periodic evaluations and the test, for choosing among trained
    agents (the shipped lander was chosen on 500) without touching the test."""
    runtime.apply_threads()
    config = policy.config
    evaluator = Evaluator(config.env_id, config.env_kwargs, policy.num_agents, min(16, episodes))
    try:
        rewards, _ = evaluator.run(policy.batched_q, validation_seeds(episodes))
    finally:
        evaluator.close()
    return rewards.mean(axis=1)
