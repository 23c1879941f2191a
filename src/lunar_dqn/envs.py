"""Making, checking, seeding and stepping the environments: one Gymnasium env per agent.

Every training episode of an agent is reset with a seed drawn from that agent's own stream
(:mod:`lunar_dqn.rng`), below ``TRAIN_SEED_LIMIT``; evaluation and test seeds lie above it. An
env's state mid-episode is rebuilt on resume by resetting with the episode's seed and replaying
the episode's actions (Box2D is deterministic for the same seed and actions).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit

from lunar_dqn import rng
from lunar_dqn.errors import ConfigError


@dataclass(frozen=True)
class EnvInfo:
    """What the network needs to know about an env."""

    obs_dim: int
    n_actions: int


def make_env(env_id: str, env_kwargs: dict[str, Any] | None = None, render_mode: str | None = None) -> gym.Env:
    """``gymnasium.make`` with errors a user can act on (unknown id, bad keyword, missing extra)."""
    kwargs = dict(env_kwargs or {})
    if render_mode is not None:
        kwargs["render_mode"] = render_mode
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return gym.make(env_id, **kwargs)
    except gym.error.DeprecatedEnv as exc:
        raise ConfigError(f"env_id '{env_id}' is deprecated ({exc}); use LunarLander-v3") from None
    except gym.error.Error as exc:
        raise ConfigError(f"unknown env_id '{env_id}': {exc}; see gymnasium.registry for ids") from None
    except (TypeError, ValueError, AssertionError) as exc:  # LunarLander asserts its kwargs' ranges
        raise ConfigError(f"env_kwargs {kwargs} do not fit {env_id}: {exc}") from None
    except ImportError as exc:
        raise ConfigError(f"{env_id} needs an extra: {exc}; pip install 'gymnasium[box2d]'") from None


def env_info(env: gym.Env, env_id: str, env_kwargs: dict[str, Any] | None = None) -> EnvInfo:
    """Check that DQN can drive ``env`` (discrete actions, flat vector observations); the message
    names what the user set (``env_kwargs``' continuous, or a continuous env id)."""
    if not isinstance(env.action_space, gym.spaces.Discrete):
        if (env_kwargs or {}).get("continuous"):
            raise ConfigError(f"env_kwargs continuous: true gives {env_id} continuous actions; DQN needs "
                              "discrete ones: drop continuous from env_kwargs")
        fix = (f"use {env_id.replace('Continuous', '')}" if "LunarLanderContinuous" in env_id
               else "choose an env with discrete actions")
        kind = type(env.action_space).__name__ + (" (continuous)" if isinstance(env.action_space, gym.spaces.Box)
                                                  else "")
        raise ConfigError(f"{env_id} has a {kind} action space; DQN needs discrete actions: {fix}")
    space = env.observation_space
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise ConfigError(f"{env_id} has observations of shape {getattr(space, 'shape', None)}; "
                          "lunar-dqn needs a flat vector observation (a 1-D Box)")
    return EnvInfo(obs_dim=int(space.shape[0]), n_actions=int(env.action_space.n))


def probe_env(env_id: str, env_kwargs: dict[str, Any]) -> EnvInfo:
    """Make the env once to validate it; returns its sizes."""
    env = make_env(env_id, env_kwargs)
    try:
        return env_info(env, env_id, env_kwargs)
    finally:
        env.close()


def train_episode_seed(agent_seed: int, episode: int) -> int:
    """The reset seed of an agent's training episode ``episode`` (0-based)."""
    return int(rng.integers(rng.TRAIN_SEED_LIMIT, agent_seed, rng.EPISODE_SEED, episode)[()])


def base_and_limit(env: gym.Env) -> tuple[gym.Env, int | None]:
    """The env to step in training and the time limit to apply ourselves.

    ``gymnasium.make`` wraps an env in ``TimeLimit``, ``OrderEnforcing`` and ``PassiveEnvChecker``,
    three Python calls a step (about 8% of an env step here, docs/benchmarks.md); where that is the
    whole chain, training steps the base env and truncates at the same step count as
    ``TimeLimit`` would (the same episodes: tests/test_networks_memory.py). Any other wrapper:
    the env as made, and no limit of ours."""
    chain, inner = [], env
    while isinstance(inner, gym.Wrapper):
        chain.append(type(inner))
        inner = inner.env
    if chain == [TimeLimit, OrderEnforcing, PassiveEnvChecker]:
        return inner, int(env._max_episode_steps)
    if chain == [OrderEnforcing, PassiveEnvChecker]:
        return inner, None
    return env, None


class TrainEnvs:
    """K training envs; per agent the current episode's index, seed, actions, return and length,
    and the observation to act on, ``obs`` ``(K, obs_dim)`` float32."""

    def __init__(self, env_id: str, env_kwargs: dict[str, Any], agent_seeds: list[int]):
        self.made = [make_env(env_id, env_kwargs) for _ in agent_seeds]
        self.envs, limits = zip(*(base_and_limit(env) for env in self.made), strict=True)
        self.limit = limits[0]
        self.agent_seeds = list(agent_seeds)
        k = len(agent_seeds)
        self.obs = np.zeros((k, env_info(self.made[0], env_id).obs_dim), np.float32)
        self.episode = np.zeros(k, dtype=np.int64)   # index of the episode in progress
        self.actions: list[list[int]] = [[] for _ in range(k)]
        self.ret = np.zeros(k)
        self.length = np.zeros(k, dtype=np.int64)

    def start(self, k: int, episode: int, replay: list[int] | None = None) -> None:
        """Reset agent ``k``'s env for ``episode``; replay ``replay`` actions to rebuild a
        mid-episode state (resume)."""
        obs, _ = self.envs[k].reset(seed=train_episode_seed(self.agent_seeds[k], episode))
        self.episode[k], self.actions[k], self.ret[k], self.length[k] = episode, [], 0.0, 0
        for action in replay or []:
            obs, _, terminated, truncated = self._step(k, action)
            if terminated or truncated:
                raise RuntimeError("replayed episode ended early: the environment is not deterministic")
        self.obs[k] = obs

    def _step(self, k: int, action: int) -> tuple[np.ndarray, float, bool, bool]:
        obs, reward, terminated, truncated, _ = self.envs[k].step(action)
        self.actions[k].append(action)
        self.ret[k] += reward
        self.length[k] += 1
        if self.limit is not None and self.length[k] >= self.limit:
            truncated = True
        return obs, reward, terminated, truncated

    def step(self, agents: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step the envs of ``agents`` ``(J,)`` with ``actions`` ``(J,)``; returns next_obs
        ``(J, obs_dim)`` float32, rewards ``(J,)`` float32, terminated and truncated ``(J,)``
        bool. ``obs`` holds the new observations afterwards."""
        j = len(agents)
        rewards = np.empty(j, np.float32)
        terminated = np.empty(j, np.bool_)
        truncated = np.empty(j, np.bool_)
        for i, (k, action) in enumerate(zip(agents.tolist(), actions.tolist(), strict=True)):
            self.obs[k], rewards[i], terminated[i], truncated[i] = self._step(k, action)
        return self.obs[agents], rewards, terminated, truncated

    def close(self) -> None:
        for env in self.made:
            env.close()
