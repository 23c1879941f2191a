"""The test protocol and periodic evaluations: K agents, fixed unseen seeds, ε recorded.

Episode ``i`` of an evaluation is reset with a fixed seed at or above
``rng.EVAL_SEED_BASE`` (periodic evaluations) or ``rng.TEST_SEED_BASE`` (the final test), never
one that training draws. With ε > 0, the coin and the random action of step ``t`` come from
(episode seed, t), so every agent meets the same episodes whatever the population.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from lunar_dqn.core import rng, runtime
from lunar_dqn.core.envs import EnvPool
from lunar_dqn.core.stats import SOLVED_AT, solved_threshold

if TYPE_CHECKING:
    from lunar_dqn.core.policy import Policy

QFunction = Callable[[torch.Tensor], torch.Tensor]  # obs (K, B, obs_dim) -> Q (K, B, A)

# Episodes in flight per agent (one batched forward per step across them). The env step is the
# floor (a hovering lander's 1,000 test episodes are a million steps); 64 rather than 16 took the
# loop around it down by 15-25% (benchmarks/final_test_speed.py), at about 135 KB per env. Never a
# function of the population size, so an agent's evaluations are the same in any population.
IN_FLIGHT = 64


def in_flight(episodes: int) -> int:
    """Episodes played at once per agent for evaluations of up to ``episodes`` episodes."""
    return max(1, min(IN_FLIGHT, episodes))


def test_seeds(trials: int, episodes: int, seed: int = 0) -> np.ndarray:
    """Reset seeds ``(trials, episodes)`` of the final test; ``seed`` picks another fixed set."""
    base = rng.TEST_SEED_BASE + seed * 10_000_000
    return base + np.arange(trials * episodes).reshape(trials, episodes)


def eval_seeds(episodes: int) -> np.ndarray:
    """Reset seeds ``(episodes,)`` of every periodic evaluation (the same each time)."""
    return rng.EVAL_SEED_BASE + np.arange(episodes)


def confirm_seeds(episodes: int) -> np.ndarray:
    """Reset seeds ``(episodes,)`` of the confirmation that ``stop_when_solved`` asks for before it
    stops an agent: disjoint from training, from the periodic evaluations (which only proposed
    the weights), from :func:`validation_seeds` and from the test, which then tests the confirmed
    weights on episodes neither choice saw."""
    return rng.EVAL_SEED_BASE + 2**26 + np.arange(episodes)


def validation_seeds(episodes: int) -> np.ndarray:
    """Reset seeds ``(episodes,)`` for choosing among trained agents (e.g. the pretrained one):
    disjoint from training, from every periodic evaluation and from the test, so neither the
    choice nor the test reuses an episode the other saw."""
    return rng.EVAL_SEED_BASE + 2**27 + np.arange(episodes)


def explore(greedy: int, seed: int, step: int, epsilon: float, n_actions: int) -> int:
    """The action at ``step`` of an evaluation episode reset with ``seed``: ``greedy``, or with
    probability ``epsilon`` a uniform one, both drawn from (episode seed, step) only."""
    if epsilon > 0 and rng.uniform(seed, rng.EVAL_COIN, step)[()] < epsilon:
        return int(rng.integers(n_actions, seed, rng.EVAL_ACTION, step)[()])
    return greedy


class Evaluator:
    """Runs episodes for K agents in lockstep, ``parallel`` = P envs per agent (slot k·P + p of an
    :class:`~lunar_dqn.core.envs.EnvPool`, the stepper training uses), reusing its envs; ``processes``
    = 2 steps half of them in a second process (the same episodes and results), ``None`` (the
    default) as the library chooses for a pool of that size (:func:`lunar_dqn.core.runtime.env_processes`)."""

    def __init__(self, env_id: str, env_kwargs: dict[str, Any], num_agents: int, parallel: int = IN_FLIGHT,
                 processes: int | None = None):
        self.env_id = env_id
        slots = num_agents * parallel
        self.pool = EnvPool(env_id, env_kwargs, slots, runtime.env_processes(slots) if processes is None else processes)
        self.num_agents, self.parallel = num_agents, parallel
        self.obs_dim, self.n_actions = self.pool.obs_dim, self.pool.n_actions

    def run(self, q_fn: QFunction, seeds: np.ndarray, epsilon: float = 0.0,
            device: torch.device | str = "cpu", agents: np.ndarray | None = None,
            on_episode: Callable[[int, int], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Play one episode per seed ``(N,)`` for every agent (or the bool ``(K,)`` ``agents``; the
        others get NaN) with the batched ``q_fn`` ``(K, B, obs_dim)`` → ``(K, B, A)``, a uniformly
        random action with probability ``epsilon`` at each step; ``on_episode(finished, in all)``
        after each episode. Returns rewards ``(K, N)`` (episode returns) and lengths ``(K, N)``."""
        k_all, slots, n = self.num_agents, self.parallel, len(seeds)
        pool = self.pool
        wanted = np.ones(k_all, bool) if agents is None else np.asarray(agents, bool)
        rewards = np.full((k_all, n), np.nan)
        lengths = np.zeros((k_all, n), dtype=np.int64)
        obs = pool.obs.reshape(k_all, slots, self.obs_dim)  # a view: the pool writes each step into it
        episode = np.full((k_all, slots), -1)  # episode index each slot plays, -1 = idle
        queue = np.zeros(k_all, dtype=np.int64)  # next episode to hand out, per agent
        finished, in_all = 0, n * int(wanted.sum())

        def assign(k: int, s: int) -> None:
            if not wanted[k] or queue[k] >= n:
                episode[k, s] = -1
                obs[k, s] = 0.0
                return
            episode[k, s] = queue[k]
            queue[k] += 1
            pool.reset(k * slots + s, int(seeds[episode[k, s]]))

        obs[...] = 0.0
        for k in range(k_all):
            for s in range(slots):
                assign(k, s)
        while (episode >= 0).any():
            q = q_fn(torch.as_tensor(obs, device=device))
            greedy = q.argmax(dim=2).cpu().numpy()
            live = np.flatnonzero(episode.reshape(-1) >= 0)  # slots k·P + p, ascending
            actions = greedy.reshape(-1)[live]
            if epsilon > 0:
                for j, slot in enumerate(live.tolist()):
                    seed = int(seeds[episode.flat[slot]])
                    actions[j] = explore(int(actions[j]), seed, int(pool.length[slot]), epsilon, self.n_actions)
            _, _, terminated, truncated = pool.step(live, actions)
            for slot in live[terminated | truncated].tolist():  # in slot order, as they are handed out
                k, s = divmod(slot, slots)
                i = episode[k, s]
                rewards[k, i], lengths[k, i] = pool.ret[slot], pool.length[slot]
                assign(k, s)
                finished += 1
                if on_episode is not None:
                    on_episode(finished, in_all)
        return rewards, lengths

    def close(self) -> None:
        self.pool.close()


def summarize_test(rewards: np.ndarray, lengths: np.ndarray, epsilon: float, seed: int,
                   solved_at: float = SOLVED_AT, time_limit: int | None = None) -> dict[str, Any]:
    """The paper's test numbers for one agent from rewards and lengths ``(trials, episodes)``;
    ``solved``: the mean reaches ``solved_at`` (the env's reward threshold, see
    :func:`lunar_dqn.core.stats.solved_threshold`); ``at_time_limit``: the share of episodes that ran
    to the env's ``time_limit`` (a lander hovering instead of landing), where it has one."""
    mean = float(rewards.mean())
    limit = {} if time_limit is None else {"time_limit": int(time_limit),
                                           "at_time_limit": float((lengths >= time_limit).mean())}
    return {
        "trials": int(rewards.shape[0]),
        "episodes_per_trial": int(rewards.shape[1]),
        "epsilon": float(epsilon),
        "test_seed": int(seed),
        "mean": mean,
        "std": float(rewards.std()),
        "trial_means": [float(x) for x in rewards.mean(axis=1)],
        "share_at_least_200": float((rewards >= SOLVED_AT).mean()),
        "mean_length": float(lengths.mean()),
        "solved": bool(mean >= solved_at),
        "solved_at": float(solved_at),
        **limit,
        "rewards": [[round(float(x), 4) for x in row] for row in rewards],
        "lengths": [[int(x) for x in row] for row in lengths],
    }


def run_test(evaluator: Evaluator, q_fn: QFunction, trials: int, episodes: int, epsilon: float = 0.0,
             seed: int = 0, device: torch.device | str = "cpu",
             agents: np.ndarray | None = None,
             on_episode: Callable[[int, int], None] | None = None) -> list[dict[str, Any] | None]:
    """The paper's test: ``trials`` × ``episodes`` episodes per agent on unseen fixed seeds.
    Returns one summary per agent (None for agents not evaluated); ``on_episode`` as for
    :meth:`Evaluator.run`."""
    seeds = test_seeds(trials, episodes, seed)
    solved_at = solved_threshold(evaluator.env_id)
    rewards, lengths = evaluator.run(q_fn, seeds.reshape(-1), epsilon, device, agents, on_episode)
    out: list[dict[str, Any] | None] = []
    for k in range(evaluator.num_agents):
        if agents is not None and not agents[k]:
            out.append(None)
            continue
        out.append(summarize_test(rewards[k].reshape(trials, episodes),
                                  lengths[k].reshape(trials, episodes), epsilon, seed, solved_at,
                                  evaluator.pool.limit))
    return out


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
