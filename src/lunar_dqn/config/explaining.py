"""What each key means under a given config (``lunar-dqn config explain``): its help from the
schema, whether the config uses it, and the replay ratio it makes; rendering only."""

from __future__ import annotations

import difflib
from dataclasses import fields
from typing import Any

from lunar_dqn.config.schema import Config
from lunar_dqn.errors import ConfigError


def unused_keys(config: Config) -> dict[str, str]:
    """The keys whose value does nothing under ``config``, each with the reason, e.g.
    ``{"epsilon_decay": "epsilon_schedule is linear"}``."""
    unused: dict[str, str] = {}
    if config.epsilon_schedule == "linear":
        unused["epsilon_decay"] = "epsilon_schedule is linear"
        if config.epsilon_steps is not None:
            unused["epsilon_fraction"] = "epsilon_steps is set (ε falls over env steps, not a fraction of the budget)"
    else:
        unused["epsilon_fraction"] = f"epsilon_schedule is {config.epsilon_schedule}, not linear"
        unused["epsilon_steps"] = f"epsilon_schedule is {config.epsilon_schedule}, not linear"
    if not config.stop_when_solved:
        for key in ("solve_threshold", "confirm_episodes", "ship_first_solved", "confirm_margin"):
            unused[key] = "stop_when_solved is false"
    if config.target_update == 0:
        no_target = "target_update is 0 (no target network: the online net bootstraps)"
        unused["target_tau"] = no_target
        unused["double_dqn"] = no_target
    unused["env_steps" if config.episodes is not None else "episodes"] = (
        "the budget is " + ("episodes" if config.episodes is not None else "env_steps"))
    if config.eval_every == 0:
        for key in ("eval_episodes", "keep_best", "capture_video", "stop_when_solved"):
            unused[key] = "eval_every is 0 (no periodic evaluations)"
    if not config.capture_video:
        unused["video_every"] = "capture_video is false"
    if config.learning_rate_schedule == "constant":
        unused["learning_rate_floor"] = "learning_rate_schedule is constant"
    if config.replay == "uniform":
        for key in ("priority_alpha", "priority_beta", "priority_eps"):
            unused[key] = "replay is uniform"
    return unused


def explain(config: Config, key: str | None = None) -> list[tuple[str, Any, str, str | None]]:
    """``(key, value, help, why unused or None)`` for every key of ``config``, or for ``key`` only
    (a :class:`ConfigError` naming the closest key if it is none)."""
    helps = {f.name: f.metadata["help"] for f in fields(Config)}
    unused, values = unused_keys(config), config.to_dict()
    if key is not None and key not in helps:
        close = difflib.get_close_matches(key, list(helps), n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise ConfigError(f"unknown config key {key!r}{hint}; lunar-dqn config explain lists them all")
    keys = [key] if key is not None else list(helps)
    return [(k, values.get(k), helps[k], unused.get(k)) for k in keys]


def regime(config: Config) -> str:
    """One line on how much learning each env step buys: the replay ratio and its parts."""
    c = config
    per_tick = c.gradient_steps * c.num_envs / c.train_every
    return (f"replay ratio: {c.gradient_steps} gradient step(s) x batch {c.batch_size} every {c.train_every} env "
            f"step(s) = {c.replay_ratio:g} sampled transitions per env step; with num_envs {c.num_envs} a tick "
            f"is {c.num_envs} env step(s) per agent and takes {per_tick:g} gradient step(s) on average")
