"""The counters of one population's training, in one record, and the checkpoint of a training.

A training's whole state is this record, the learner's tensors and counters, the replay memory's,
the best evaluation's weights, the env pool's episodes in progress and the logs' lengths (the
random streams are counter-based, so they need nothing saved). :meth:`TrainState.to_json` and
:meth:`TrainState.from_json` go over the record's fields, so a new counter is one line here and a
checkpoint cannot drift from it; :func:`save_training` and :func:`load_training` write and read
the whole of it (the file's layout: docs/run-directory.md).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from lunar_dqn.core.memory import FORMAT as MEMORY_FORMAT
from lunar_dqn.core.memory import ReplayMemory
from lunar_dqn.core.stats import MEAN_WINDOW
from lunar_dqn.errors import RunDirError
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint, non_finite_rows, save_checkpoint
from lunar_dqn.training.budget import Budget
from lunar_dqn.training.progress import Progress

if TYPE_CHECKING:
    from lunar_dqn.core.learner import Learner


def _per_agent(dtype: type, missing: Any = None) -> Any:
    """A ``(K,)`` array field of ``dtype``; ``missing``: its value in a checkpoint written before the
    field existed (None: always there)."""
    return field(default=None, metadata={"dtype": dtype, "missing": missing})


@dataclass
class TrainState:
    """Per agent ``(K,)``: env steps, episodes and gradient updates so far, whether it still trains
    (``active``) or was stopped by an ``on_evaluation`` hook (``stopped``: not tested), the loss sum
    and count since its last episode, its best periodic evaluation's mean and env step, the env
    step at which ``stop_when_solved`` confirmed it solved (-1: not) and that confirmation's mean; the last
    100 training returns of each agent (``recent``), its episodes at the last checkpoint
    (``checkpointed_at``); and the population's seconds in periodic evaluations and their count."""

    env_steps: np.ndarray = _per_agent(np.int64)
    episodes: np.ndarray = _per_agent(np.int64)
    updates: np.ndarray = _per_agent(np.int64)
    active: np.ndarray = _per_agent(bool)
    stopped: np.ndarray = _per_agent(bool, missing=False)
    loss_sum: np.ndarray = _per_agent(np.float64)
    loss_n: np.ndarray = _per_agent(np.int64)
    best_mean: np.ndarray = _per_agent(np.float64)
    best_step: np.ndarray = _per_agent(np.int64)
    solved_step: np.ndarray = _per_agent(np.int64, missing=-1)  # env step of the confirmed solve; -1: none
    solved_mean: np.ndarray = _per_agent(np.float64, missing=math.nan)  # its confirmation's mean reward
    checkpointed_at: np.ndarray = _per_agent(np.int64, missing=0)  # older checkpoints: one more checkpoint soon
    recent: list[deque[float]] = field(default_factory=list)
    eval_s: float = 0.0
    eval_count: int = 0

    @classmethod
    def new(cls, k: int) -> TrainState:
        """The state of ``k`` agents before their first step."""
        return cls(env_steps=np.zeros(k, dtype=np.int64), episodes=np.zeros(k, dtype=np.int64),
                   updates=np.zeros(k, dtype=np.int64), active=np.ones(k, dtype=bool),
                   stopped=np.zeros(k, dtype=bool), loss_sum=np.zeros(k), loss_n=np.zeros(k, dtype=np.int64),
                   best_mean=np.full(k, -np.inf), best_step=np.full(k, -1, dtype=np.int64),
                   solved_step=np.full(k, -1, dtype=np.int64), solved_mean=np.full(k, np.nan),
                   checkpointed_at=np.zeros(k, dtype=np.int64), recent=[deque(maxlen=MEAN_WINDOW) for _ in range(k)])

    def progress(self, budget: Budget, epsilon: np.ndarray, steps_per_s: float) -> Progress:
        """The progress record of this state against ``budget``, ``epsilon`` ``(K,)`` (averaged over
        the agents still training; at the end, all)."""
        means = [np.mean(r) for r in self.recent if r]
        solved = self.solved_step >= 0  # done: the rest of a solved agent's budget is never spent
        rest = budget.limit - np.minimum(budget.spent(self.episodes, self.env_steps), budget.limit)
        return Progress(episodes=int(self.episodes.sum()), env_steps=int(self.env_steps.sum()),
                        done_units=budget.done_units(self.episodes, self.env_steps) + int(rest[solved].sum()),
                        total_units=budget.total, solved=int(solved.sum()),
                        mean_reward=float(np.mean(means)) if means else math.nan,
                        epsilon=float(np.mean(epsilon[self.active] if self.active.any() else epsilon)),
                        steps_per_s=steps_per_s, unit=budget.unit, agents=len(self.env_steps))

    def stop_reasons(self, budget: Budget, diverged: np.ndarray, ship_first_solved: bool) -> list[str]:
        """Why each agent stopped (a key of :data:`lunar_dqn.training.scoring.STOP_REASONS`), given
        which ``diverged`` ``(K,)`` and whether the population shipped its first solved agent."""
        spent = budget.spent(self.episodes, self.env_steps)
        outrun = ship_first_solved and bool((self.solved_step >= 0).any())
        return ["diverged" if diverged[k] else "outrun" if outrun and self.stopped[k]
                else "pruned" if self.stopped[k]
                else "solved" if self.solved_step[k] >= 0
                else "budget" if spent[k] >= budget.limit[k] else "mean_reward" for k in range(len(self.env_steps))]

    def end_episode(self, k: int, reward: float) -> tuple[int, float, float]:
        """Count agent ``k``'s episode of return ``reward`` as finished: (its index, the mean of
        its last 100 returns, its mean loss since the last episode, NaN if it took no gradient step)."""
        loss = self.loss_sum[k] / self.loss_n[k] if self.loss_n[k] else math.nan
        self.loss_sum[k], self.loss_n[k] = 0.0, 0
        self.recent[k].append(reward)
        episode = int(self.episodes[k])
        self.episodes[k] += 1
        return episode, float(np.mean(self.recent[k])), float(loss)

    def checkpoint_due(self, every: int) -> bool:
        """Whether an agent has ended ``every`` episodes (0: never) since the last checkpoint.
        Counted per agent, so that agents that stopped early (their episodes done, or diverged)
        never hold back the checkpoints of those still training."""
        return bool(every) and bool((self.episodes - self.checkpointed_at >= every).any())

    def to_json(self) -> dict[str, Any]:
        """Every field as plain JSON data (arrays and windows as lists)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = value.tolist() if isinstance(value, np.ndarray) else \
                [list(r) for r in value] if f.name == "recent" else value
        return out

    @classmethod
    def from_json(cls, data: dict[str, Any], k: int) -> TrainState:
        """The inverse of :meth:`to_json` for ``k`` agents (a field a checkpoint predates takes its
        ``missing`` value)."""
        values: dict[str, Any] = {}
        for f in fields(cls):
            if "dtype" in f.metadata:
                raw = data.get(f.name, [f.metadata["missing"]] * k) if f.metadata["missing"] is not None \
                    else data[f.name]
                values[f.name] = np.asarray(raw, dtype=f.metadata["dtype"])
            elif f.name == "recent":
                values[f.name] = [deque(r, maxlen=MEAN_WINDOW) for r in data[f.name]]
            else:
                values[f.name] = type(f.default)(data[f.name])
        return cls(**values)


def save_training(run_dir: Path, state: TrainState, learner: Learner, memory: ReplayMemory, best_theta: torch.Tensor,
                  compiled: bool, flat: dict[str, Any]) -> None:
    """Write a training's checkpoint in ``run_dir`` (``rundir.CHECKPOINT``): the learner's tensors
    under their own names and its counters as "learner", the memory's tensors as ``memory_<name>``
    and counters as "memory", ``best_theta`` ``(K, P)``, the record's fields, whether the step was
    compiled, and ``flat`` (the env pool's episodes in progress, wall_s, the logs' lengths) at the
    top level."""
    learner_tensors, learner_counters = learner.state()
    memory_tensors, memory_counters = memory.state()
    tensors = {**learner_tensors, **{f"memory_{n}": t for n, t in memory_tensors.items()}, "best_theta": best_theta}
    saved = {**state.to_json(), "learner": learner_counters, "compiled": compiled, "memory": memory_counters, **flat}
    save_checkpoint(run_dir / rundir.CHECKPOINT, tensors, saved)


def check_tensors(run_dir: Path, tensors: dict[str, torch.Tensor], learner: Learner, memory: ReplayMemory,
                  best_theta: torch.Tensor) -> None:
    """Refuse (:class:`RunDirError`) a checkpoint's ``tensors`` whose weights, Adam moments or
    replay memory have another shape than this config's, or whose weights or moments hold a NaN
    or an infinity (a training never writes one: a diverged agent keeps its last finite weights)."""
    learner_tensors, _ = learner.state()
    expected = {**{name: t.shape for name, t in learner_tensors.items()}, "best_theta": best_theta.shape,
                "memory_obs": memory.obs.shape}
    for name, shape in expected.items():
        if name not in tensors and (name.startswith("adam_beta") or name == "average"):
            continue  # an older checkpoint: load_state derives them
        found = tuple(tensors[name].shape) if name in tensors else None
        if found != tuple(shape):
            raise RunDirError(f"{run_dir}: the checkpoint's {name} has shape {found} but config.yaml "
                              f"describes {tuple(shape)}; config.yaml was edited or comes from another run")
    for name in expected:
        if name in tensors and not name.startswith("memory_"):
            bad = non_finite_rows(tensors[name])
            if bad:
                raise RunDirError(f"{run_dir}: the checkpoint's {name} holds values that are not finite (NaN or "
                                  f"inf) for agent{'s' if len(bad) > 1 else ''} {', '.join(map(str, bad))}; it "
                                  "cannot be resumed: train it again, or restore an intact checkpoint/")


def load_training(run_dir: Path, learner: Learner, memory: ReplayMemory, best_theta: torch.Tensor,
                  k: int) -> tuple[TrainState, dict[str, Any]]:
    """Read what :func:`save_training` wrote into ``learner``, ``memory`` and ``best_theta``;
    (the record of ``k`` agents, the whole saved JSON). A checkpoint whose memory format or
    shapes do not fit this build and config is refused with :class:`RunDirError`."""
    tensors, saved = load_checkpoint(run_dir / rundir.CHECKPOINT)
    found_format = saved.get("memory", {}).get("format", 1)  # format 1 had no "format" key
    if found_format != MEMORY_FORMAT:
        raise RunDirError(f"{run_dir}: its checkpoint holds a replay memory of format {found_format} "
                          f"(an older lunar-dqn), which this version (format {MEMORY_FORMAT}) cannot resume; "
                          "train it again")
    check_tensors(run_dir, tensors, learner, memory, best_theta)
    learner.load_state(tensors, saved["learner"])
    memory.load_state({n: tensors[f"memory_{n}"] for n in memory.arrays}, saved["memory"])
    best_theta.copy_(tensors["best_theta"])
    return TrainState.from_json(saved, k), saved
