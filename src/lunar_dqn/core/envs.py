"""Making, checking, seeding and stepping the environments: E Gymnasium envs per agent, in one pool.

Every training episode of an agent is reset with a seed drawn from that agent's own stream
(:mod:`lunar_dqn.core.rng`), below ``TRAIN_SEED_LIMIT``; evaluation and test seeds lie above it. An
env's state mid-episode is rebuilt on resume by resetting with the episode's seed and replaying
the episode's actions (Box2D is deterministic for the same seed and actions).
"""

from __future__ import annotations

import contextlib
import difflib
import mmap
import signal
import warnings
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit

from lunar_dqn.core import rng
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
    except gym.error.Error:
        raise ConfigError(unknown_env_message(env_id)) from None
    except (TypeError, ValueError, AssertionError) as exc:  # LunarLander asserts its kwargs' ranges
        raise ConfigError(f"env_kwargs {kwargs} do not fit {env_id}: {exc}") from None
    except ImportError as exc:
        raise ConfigError(f"{env_id} needs an extra: {exc}; pip install 'gymnasium[box2d]'") from None


LIST_IDS = "python -c 'import gymnasium; print(*gymnasium.registry)'"  # how a user lists the ids


def unknown_env_message(env_id: str) -> str:
    """One line for an ``env_id`` Gymnasium does not know: the nearest registered id (by name,
    ignoring case), else this project's env, and how to list them all."""
    ids = sorted(str(i) for i in gym.registry)
    lowered = {i.lower(): i for i in ids}
    close = difflib.get_close_matches(env_id.lower(), list(lowered), n=1, cutoff=0.6)
    nearest = f"did you mean '{lowered[close[0]]}'?" if close else "this project's env is 'LunarLander-v3';"
    return f"unknown env_id '{env_id}': Gymnasium has no such environment; {nearest} list the ids with {LIST_IDS}"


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


class EnvPool:
    """Envs in slots, one batch of slots stepped per call: the one stepper of training, periodic
    evaluations and the test. Each slot steps its base env with the time limit applied here (see
    :func:`base_and_limit`), and keeps its running episode's return and length; ``obs``
    ``(slots, obs_dim)`` float32 holds each slot's observation to act on. Who owns which slots
    and which seed starts each episode is the caller's: :class:`TrainEnvs` (slot k·E + e is env
    e of agent k) and :class:`lunar_dqn.core.evaluate.Evaluator` (slot k·P + p, P episodes in flight).

    ``processes`` = 2 steps the odd slots in a second (forked) process while this one steps the
    even ones, over shared memory: the same episodes, on two cores (see :class:`_Helper`). Odd and
    even, not upper and lower halves: an evaluation of fewer episodes than slots fills the first
    slots, and both processes get some. Every slot's env is made here either way, so both give
    the same results."""

    def __init__(self, env_id: str, env_kwargs: dict[str, Any], slots: int, processes: int = 1):
        if processes not in (1, 2):
            raise ConfigError(f"an env pool runs in 1 or 2 processes, not {processes}")
        self.made = [make_env(env_id, env_kwargs) for _ in range(slots)]
        self.envs, limits = zip(*(base_and_limit(env) for env in self.made), strict=True)
        self.limit = limits[0]
        info = env_info(self.made[0], env_id)
        self.obs_dim, self.n_actions = info.obs_dim, info.n_actions
        two = processes == 2 and slots >= 2
        self.remote = (np.arange(slots) % 2 == 1) & two  # (slots,) bool: stepped by the helper
        self._shared = _Shared(slots, info.obs_dim)
        self.obs, self.ret, self.length = self._shared.obs, self._shared.ret, self._shared.length
        self._helper = _Helper(self) if two else None

    @property
    def processes(self) -> int:
        """1, or 2 where a helper process steps the odd slots."""
        return 1 if self._helper is None else 2

    def reset(self, slot: int, seed: int) -> None:
        """Start a new episode in ``slot``, reset with ``seed``."""
        if self.remote[slot]:
            self._helper.reset(slot, seed)
        else:
            self._reset_here(slot, seed)

    def _reset_here(self, slot: int, seed: int) -> None:
        self.obs[slot], _ = self.envs[slot].reset(seed=seed)
        self.ret[slot], self.length[slot] = 0.0, 0

    def step_one(self, slot: int, action: int) -> tuple[float, bool, bool]:
        """Step ``slot`` with ``action``: (reward, terminated, truncated); ``obs[slot]`` is the new
        observation and the slot's return and length count the step."""
        if self.remote[slot]:
            rewards, terminated, truncated = self._helper.step(np.array([slot]), np.array([action]))
            return float(rewards[0]), bool(terminated[0]), bool(truncated[0])
        return self._step_here(slot, action)

    def _step_here(self, slot: int, action: int) -> tuple[float, bool, bool]:
        obs, reward, terminated, truncated, _ = self.envs[slot].step(action)
        self.obs[slot] = obs
        self.ret[slot] += reward
        self.length[slot] += 1
        if self.limit is not None and self.length[slot] >= self.limit:
            truncated = True
        return reward, terminated, truncated

    def step(self, slots: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step ``slots`` ``(J,)`` with ``actions`` ``(J,)``; returns next_obs ``(J, obs_dim)``
        float32, rewards ``(J,)`` float32, terminated and truncated ``(J,)`` bool."""
        j = len(slots)
        rewards = np.empty(j, np.float32)
        terminated = np.empty(j, np.bool_)
        truncated = np.empty(j, np.bool_)
        if self._helper is None:  # one process (training's case): the plain loop
            for i, (slot, action) in enumerate(zip(slots.tolist(), actions.tolist(), strict=True)):
                rewards[i], terminated[i], truncated[i] = self._step_here(slot, action)
            return self.obs[slots], rewards, terminated, truncated
        away = self.remote[slots]
        if away.any():  # the helper steps its slots while this process steps the rest
            self._helper.send_step(slots[away], actions[away])
        here = np.flatnonzero(~away)
        for i, slot, action in zip(here.tolist(), slots[here].tolist(), actions[here].tolist(), strict=True):
            rewards[i], terminated[i], truncated[i] = self._step_here(slot, action)
        if away.any():
            rewards[away], terminated[away], truncated[away] = self._helper.wait_step(slots[away])
        return self.obs[slots], rewards, terminated, truncated

    def close(self) -> None:
        if self._helper is not None:
            self._helper.close()
            self._helper = None
        for env in self.made:
            env.close()


class _Shared:
    """The arrays a pool's two processes both see: one anonymous shared mapping (inherited by the
    forked helper), carved into each slot's observation, return, length, and the helper's
    mailbox (action, seed, reward, terminated, truncated and a mask of the slots to serve)."""

    def __init__(self, slots: int, obs_dim: int):
        layout = [("obs", np.float32, (slots, obs_dim)), ("ret", np.float64, (slots,)),
                  ("length", np.int64, (slots,)), ("action", np.int64, (slots,)), ("seed", np.int64, (slots,)),
                  ("reward", np.float64, (slots,)), ("terminated", np.bool_, (slots,)),
                  ("truncated", np.bool_, (slots,)), ("want", np.bool_, (slots,))]
        sizes = [int(np.prod(shape)) * np.dtype(dtype).itemsize for _, dtype, shape in layout]
        self.buffer = mmap.mmap(-1, max(8, sum(-(-n // 8) * 8 for n in sizes)))  # MAP_SHARED | MAP_ANONYMOUS
        offset = 0
        for (name, dtype, shape), size in zip(layout, sizes, strict=True):
            setattr(self, name, np.frombuffer(self.buffer, dtype, int(np.prod(shape)), offset).reshape(shape))
            offset += -(-size // 8) * 8


class _Helper:
    """The second process of an :class:`EnvPool`: forked after every env was made, it steps the
    pool's ``remote`` slots on command (a byte through a pipe: ``s`` step the wanted slots,
    ``r`` reset them with their seeds, ``q`` quit) and answers ``k``, or ``e`` and the error. It
    never touches torch, ignores SIGINT (the parent stops the run) and ends when the parent does
    (its end of the pipe closes)."""

    def __init__(self, pool: EnvPool):
        import multiprocessing as mp

        self.shared = pool._shared
        ctx = mp.get_context("fork")  # no re-import of the caller's script; the child only steps Box2D
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_serve, args=(pool, child, self.conn), daemon=True,
                                   name="lunar-dqn-envs")
        self.process.start()
        child.close()

    def _ask(self, command: bytes) -> None:
        try:
            self.conn.send_bytes(command)
        except OSError as exc:
            raise RuntimeError(f"the env pool's helper process has died ({exc})") from None

    def _answer(self) -> None:
        try:
            reply = self.conn.recv_bytes()
        except (EOFError, OSError):
            raise RuntimeError("the env pool's helper process has died") from None
        if reply != b"k":
            raise RuntimeError(f"the env pool's helper process failed: {reply[1:].decode(errors='replace')}")

    def send_step(self, slots: np.ndarray, actions: np.ndarray) -> None:
        self.shared.want[:] = False
        self.shared.want[slots] = True
        self.shared.action[slots] = actions
        self._ask(b"s")

    def wait_step(self, slots: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        self._answer()
        return self.shared.reward[slots], self.shared.terminated[slots], self.shared.truncated[slots]

    def step(self, slots: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        self.send_step(slots, actions)
        return self.wait_step(slots)

    def reset(self, slot: int, seed: int) -> None:
        self.shared.want[:] = False
        self.shared.want[slot] = True
        self.shared.seed[slot] = seed
        self._ask(b"r")
        self._answer()

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.conn.send_bytes(b"q")
        self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


def _serve(pool: EnvPool, conn: Any, parent_end: Any) -> None:
    """The helper's loop (see :class:`_Helper`). It closes its copy of the parent's end of the
    pipe first, so that the pipe closes when the parent dies."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent_end.close()
    shared = pool._shared
    while True:
        try:
            command = conn.recv_bytes()
        except (EOFError, OSError):  # the parent is gone
            return
        if command == b"q":
            return
        try:
            for slot in np.flatnonzero(shared.want).tolist():
                if command == b"s":
                    reward, shared.terminated[slot], shared.truncated[slot] = pool._step_here(
                        slot, int(shared.action[slot]))
                    shared.reward[slot] = reward
                else:
                    pool._reset_here(slot, int(shared.seed[slot]))
            conn.send_bytes(b"k")
        except Exception as exc:  # noqa: BLE001  (the parent raises it)
            conn.send_bytes(b"e" + f"{type(exc).__name__}: {exc}".encode())


class TrainEnvs(EnvPool):
    """The training envs of K agents, E (``num_envs``) each: slot ``k·E + e`` is env e of agent k,
    with its episode in progress (its index among the agent's episodes and its actions so far,
    which rebuild it on resume).

    An agent's episodes are numbered in the order its envs start them (env 0..E−1 first, then
    whichever env ends one, in slot order within a tick), and episode i is reset with the seed
    :func:`train_episode_seed` (agent seed, i): so the episodes an agent meets depend only on its
    own seed and actions, and E = 1 plays episodes 0, 1, 2, ... as before envs were an axis."""

    def __init__(self, env_id: str, env_kwargs: dict[str, Any], agent_seeds: list[int], num_envs: int = 1,
                 processes: int = 1):
        super().__init__(env_id, env_kwargs, len(agent_seeds) * num_envs, processes)
        self.num_envs = num_envs
        self.agent_seeds = list(agent_seeds)
        self.episode = np.zeros(len(self.made), dtype=np.int64)   # index of the episode in progress
        self.next_episode = np.zeros(len(agent_seeds), dtype=np.int64)  # per agent: the next one to start
        self.actions: list[list[int]] = [[] for _ in self.made]

    def start(self, slot: int, episode: int | None = None, replay: list[int] | None = None) -> None:
        """Reset ``slot``'s env for ``episode`` (default: its agent's next episode); replay
        ``replay`` actions to rebuild a mid-episode state (resume)."""
        k = slot // self.num_envs
        if episode is None:
            episode = int(self.next_episode[k])
        self.next_episode[k] = max(self.next_episode[k], episode + 1)
        self.reset(slot, train_episode_seed(self.agent_seeds[k], episode))
        self.episode[slot], self.actions[slot] = episode, []
        for action in replay or []:
            _, terminated, truncated = self.step_one(slot, action)
            if terminated or truncated:
                raise RuntimeError("replayed episode ended early: the environment is not deterministic")

    def step_one(self, slot: int, action: int) -> tuple[float, bool, bool]:
        self.actions[slot].append(action)
        return super().step_one(slot, action)

    def step(self, slots: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        for slot, action in zip(slots.tolist(), actions.tolist(), strict=True):
            self.actions[slot].append(action)
        return super().step(slots, actions)

    def state(self, active: np.ndarray) -> dict[str, list]:
        """What a checkpoint needs to rebuild the episodes in progress of the ``active`` agents
        ``(K,)``: per agent the episode index and the actions so far of each of its envs."""
        e = self.num_envs
        return {"env_episode": [self.episode[k * e:(k + 1) * e].tolist() for k in range(len(active))],
                "env_actions": [[list(a) for a in self.actions[k * e:(k + 1) * e]] if active[k] else []
                                for k in range(len(active))],
                "next_episode": self.next_episode.tolist()}

    def restore(self, state: dict[str, Any], active: np.ndarray, episodes: np.ndarray) -> None:
        """Rebuild the active agents' episodes from :meth:`state` (or from a checkpoint written
        before envs were an axis: one env per agent, its ``actions``, episode = episodes done)."""
        if "env_actions" not in state:
            state = {"env_episode": [[int(n)] for n in episodes], "env_actions": [[a] for a in state["actions"]],
                     "next_episode": [int(n) + 1 for n in episodes]}
        self.next_episode[:] = state["next_episode"]
        for k in np.nonzero(active)[0]:
            for e, (episode, actions) in enumerate(zip(state["env_episode"][k], state["env_actions"][k], strict=True)):
                self.start(int(k) * self.num_envs + e, int(episode), actions)
