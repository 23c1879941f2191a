"""The builder: a population's configs read once into the values each part of a training takes.

A population is K configs that agree on :data:`lunar_dqn.config.SHARED_FIELDS`. :func:`build`
turns them into a :class:`Population`: per-agent arrays ``(K,)`` and shared values, grouped by the
part that uses them (the env, the network, the learner, the replay, exploration, the budget, the
scoring, compiling). This module is the only one under training that reads a :class:`Config`;
each part takes its own spec, and each ``*_spec`` function here can build one part's alone (tests
do). A replay kind is one entry of :data:`REPLAYS`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from lunar_dqn.config import Config
from lunar_dqn.core.envs import probe_env
from lunar_dqn.core.exploration import EpsilonSchedule
from lunar_dqn.core.learner import LearnerSpec
from lunar_dqn.core.memory import ReplayMemory
from lunar_dqn.core.networks import Layout
from lunar_dqn.core.stats import solved_threshold
from lunar_dqn.training.budget import Budget, Phases
from lunar_dqn.training.compiling import EPISODE_STEPS_GUESS, CompileSpec
from lunar_dqn.training.scoring import ScoringSpec


@dataclass(frozen=True, eq=False)
class ReplaySpec:
    """A population's replay memory: its kind (a key of :data:`REPLAYS`), the values every kind
    takes, and the kind's own (``options``: prioritized's ``alpha``, ``beta``, ``eps``)."""

    kind: str
    capacity: int          # transitions per agent
    batch_size: int
    n_step: int
    num_envs: int          # E: one ring per env of each agent
    gammas: tuple[float, ...]  # (K,) each agent's γ, for its n-step returns
    seeds: tuple[int, ...]     # (K,) each agent's REPLAY stream
    options: dict[str, float]


def _prioritized(**kwargs: Any) -> ReplayMemory:
    from lunar_dqn.core.prioritized import PrioritizedMemory  # only where a population asks for it

    return PrioritizedMemory(**kwargs)


# replay kind -> its class (called with ReplayMemory's arguments and the spec's options)
REPLAYS: dict[str, Callable[..., ReplayMemory]] = {"uniform": ReplayMemory, "prioritized": _prioritized}


def make_replay(spec: ReplaySpec, obs_dim: int, device: torch.device | str = "cpu") -> ReplayMemory:
    """The replay memory of ``spec``'s kind for observations of ``obs_dim``, with its REPLAY stream."""
    return REPLAYS[spec.kind](num_agents=len(spec.seeds), capacity=spec.capacity, obs_dim=obs_dim,
                              device=torch.device(device), n_step=spec.n_step, gammas=list(spec.gammas),
                              num_envs=spec.num_envs, seeds=list(spec.seeds), batch_size=spec.batch_size,
                              **spec.options)


@dataclass(frozen=True, eq=False)
class Population:
    """What a training of ``len(configs)`` agents is built from (:func:`build`). ``configs`` are
    carried as they are for the run files (config.yaml, the model file); no part reads them."""

    configs: tuple[Config, ...]
    env_id: str
    env_kwargs: dict[str, Any]
    num_envs: int          # E, envs per agent
    truncation: str        # "bootstrap" or "terminal": done_flags'
    obs_dim: int
    n_actions: int
    seeds: np.ndarray      # (K,)
    device: str            # the config's request: "auto", "cpu" or "cuda"
    layout: Layout
    learner: LearnerSpec
    replay: ReplaySpec
    epsilon: EpsilonSchedule
    budget: Budget
    phases: Phases
    scoring: ScoringSpec
    compile: CompileSpec
    stop_at: np.ndarray    # (K,) a 100-episode training mean that stops the agent (inf: none)
    checkpoint_every: int  # episodes of any agent between checkpoints (0: only at the end)
    ship_first_solved: bool

    @property
    def k(self) -> int:
        """The number of agents."""
        return len(self.configs)


def build(configs: Sequence[Config]) -> Population:
    """A population's spec from its configs; probes the env first (an unknown env, or one that
    does not fit, is refused before anything is made)."""
    first = configs[0]
    info = probe_env(first.env_id, first.env_kwargs)
    return Population(
        configs=tuple(configs), env_id=first.env_id, env_kwargs=first.env_kwargs, num_envs=first.num_envs,
        truncation=first.truncation, obs_dim=info.obs_dim, n_actions=info.n_actions,
        seeds=_column(configs, "seed", np.int64), device=first.device,
        layout=layout_of(configs, info.obs_dim, info.n_actions), learner=learner_spec(configs),
        replay=replay_spec(configs), epsilon=epsilon_schedule(configs), budget=budget_of(configs),
        phases=phases_of(configs), scoring=scoring_spec(configs), compile=compile_spec(configs),
        stop_at=np.array([math.inf if c.stop_mean_reward is None else c.stop_mean_reward for c in configs]),
        checkpoint_every=first.checkpoint_every, ship_first_solved=first.ship_first_solved)


def _column(configs: Sequence[Config], key: str, dtype: Any = np.float64) -> np.ndarray:
    """``(K,)``: one key of every config."""
    return np.array([getattr(c, key) for c in configs], dtype=dtype)


def layout_of(configs: Sequence[Config], obs_dim: int, n_actions: int) -> Layout:
    """The network of a population: ``hidden_sizes`` between the env's observation and actions."""
    first = configs[0]
    return Layout((obs_dim, *first.hidden_sizes, n_actions), layer_norm=first.layer_norm, dueling=first.dueling)


def learner_spec(configs: Sequence[Config]) -> LearnerSpec:
    """The learner's values of a population."""
    return LearnerSpec(
        seeds=_column(configs, "seed", np.int64), learning_rate=_column(configs, "learning_rate"),
        lr_schedule=tuple((c.learning_rate_schedule, c.learning_rate_floor) for c in configs),
        adam_betas=np.array([c.adam_betas for c in configs], dtype=np.float64).reshape(len(configs), 2),
        adam_eps=_column(configs, "adam_eps"), gamma=_column(configs, "gamma"),
        max_grad_norm=_column(configs, "max_grad_norm"), divergence_loss=_column(configs, "divergence_loss"),
        target_update=_column(configs, "target_update", np.int64), target_tau=_column(configs, "target_tau"),
        eval_average=_column(configs, "eval_average"), double_dqn=configs[0].double_dqn, loss=configs[0].loss)


def replay_spec(configs: Sequence[Config]) -> ReplaySpec:
    """The replay memory of a population (``replay``: uniform or prioritized)."""
    first = configs[0]
    options = ({} if first.replay == "uniform" else
               {"alpha": first.priority_alpha, "beta": first.priority_beta, "eps": first.priority_eps})
    return ReplaySpec(first.replay, first.memory_size, first.batch_size, first.n_step, first.num_envs,
                      tuple(c.gamma for c in configs), tuple(c.seed for c in configs), options)


def epsilon_schedule(configs: Sequence[Config]) -> EpsilonSchedule:
    """ε of a population: the linear schedule's horizon is ``epsilon_steps`` env steps, or where
    that is null ``epsilon_fraction`` of the budget in its own unit."""
    by_episodes = np.array([c.epsilon_steps is None and c.budget[0] == "episodes" for c in configs])
    horizon = np.array([float(c.epsilon_steps) if c.epsilon_steps is not None
                        else max(c.epsilon_fraction * c.budget[1], 1.0) for c in configs])
    return EpsilonSchedule(configs[0].epsilon_schedule, _column(configs, "epsilon_start"),
                           _column(configs, "epsilon_min"), _column(configs, "epsilon_decay"), by_episodes, horizon)


def budget_of(configs: Sequence[Config]) -> Budget:
    """The budget of a population (its kind is one, :func:`lunar_dqn.config.check_population`)."""
    return Budget(configs[0].budget[0] == "episodes", np.array([c.budget[1] for c in configs], dtype=np.int64))


def phases_of(configs: Sequence[Config]) -> Phases:
    """The learning phases of a population."""
    return Phases(np.array([c.learning_starts for c in configs]), np.array([c.train_every for c in configs]),
                  np.array([c.gradient_steps for c in configs]), configs[0].batch_size)


def scoring_spec(configs: Sequence[Config]) -> ScoringSpec:
    """The evaluations, the solve confirmation and the test of a population."""
    first = configs[0]
    env_threshold = solved_threshold(first.env_id) if first.stop_when_solved else math.nan
    solve_at = np.array([env_threshold if c.solve_threshold is None else c.solve_threshold for c in configs])
    return ScoringSpec(
        env_id=first.env_id, env_kwargs=first.env_kwargs, seeds=_column(configs, "seed", np.int64),
        eval_every=first.eval_every, eval_episodes=first.eval_episodes, eval_epsilon=first.eval_epsilon,
        stop_when_solved=first.stop_when_solved, solve_at=solve_at,
        confirm_at=solve_at + _column(configs, "confirm_margin"), confirm_episodes=first.confirm_episodes,
        capture_video=first.capture_video, video_every=first.video_every, keep_best=first.keep_best,
        test_trials=first.test_trials, test_episodes=first.test_episodes)


def gradient_steps_in_budget(config: Config) -> int:
    """About how many gradient steps one agent's budget holds."""
    kind, amount = config.budget
    env_steps = amount if kind == "env_steps" else amount * EPISODE_STEPS_GUESS
    return max(env_steps - config.learning_starts, 0) // config.train_every * config.gradient_steps


def compile_spec(configs: Sequence[Config]) -> CompileSpec:
    """Whether and how a population compiles its gradient step."""
    return CompileSpec(configs[0].compile, max(gradient_steps_in_budget(c) for c in configs),
                       max(c.gradient_steps * -(-c.num_envs // c.train_every) for c in configs))
