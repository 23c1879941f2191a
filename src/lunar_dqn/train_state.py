"""The counters of one population's training, in one record with one generic save and restore.

A training's whole state is this record, the learner's tensors and counters, the replay memory's,
the env pool's episodes in progress and the logs' lengths (the random streams are counter-based,
so they need nothing saved). :meth:`TrainState.to_json` and :meth:`TrainState.from_json` go over
the record's fields, so a new counter is one line here and a checkpoint cannot drift from it.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from lunar_dqn.stats import MEAN_WINDOW


def _per_agent(dtype: type, missing: Any = None) -> Any:
    """A ``(K,)`` array field of ``dtype``; ``missing``: its value in a checkpoint written before the
    field existed (None: always there)."""
    return field(default=None, metadata={"dtype": dtype, "missing": missing})


@dataclass
class TrainState:
    """Per agent ``(K,)``: env steps, episodes and gradient updates so far, whether it still trains
    (``active``) or was stopped by an ``on_evaluation`` hook (``stopped``: not tested), the loss sum
    and count since its last episode, its best periodic evaluation's mean and env step; the last
    100 training returns of each agent (``recent``); and the population's seconds in periodic
    evaluations, their count and the last checkpoint's mark (episodes // checkpoint_every)."""

    env_steps: np.ndarray = _per_agent(np.int64)
    episodes: np.ndarray = _per_agent(np.int64)
    updates: np.ndarray = _per_agent(np.int64)
    active: np.ndarray = _per_agent(bool)
    stopped: np.ndarray = _per_agent(bool, missing=False)
    loss_sum: np.ndarray = _per_agent(np.float64)
    loss_n: np.ndarray = _per_agent(np.int64)
    best_mean: np.ndarray = _per_agent(np.float64)
    best_step: np.ndarray = _per_agent(np.int64)
    recent: list[deque[float]] = field(default_factory=list)
    eval_s: float = 0.0
    eval_count: int = 0
    checkpoint_mark: int = 0

    @classmethod
    def new(cls, k: int) -> TrainState:
        """The state of ``k`` agents before their first step."""
        return cls(env_steps=np.zeros(k, dtype=np.int64), episodes=np.zeros(k, dtype=np.int64),
                   updates=np.zeros(k, dtype=np.int64), active=np.ones(k, dtype=bool),
                   stopped=np.zeros(k, dtype=bool), loss_sum=np.zeros(k), loss_n=np.zeros(k, dtype=np.int64),
                   best_mean=np.full(k, -np.inf), best_step=np.full(k, -1, dtype=np.int64),
                   recent=[deque(maxlen=MEAN_WINDOW) for _ in range(k)])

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
