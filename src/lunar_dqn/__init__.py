"""lunar-dqn: Deep Q-Learning on Gymnasium's Lunar Lander, trained as batched populations.

Python API::

    import lunar_dqn
    config = lunar_dqn.make_config("default", overrides={"env_steps": 50_000})
    result = lunar_dqn.train(config, "runs/demo", seeds=3)
    policy = lunar_dqn.load("runs/demo", agent=0)
    action = policy(obs)                      # obs: np.ndarray (8,) -> int
    summary = lunar_dqn.evaluate(policy)[0]   # 10 trials x 100 greedy episodes

The names below load their module on first use, so that ``import lunar_dqn`` (and the command
line's ``--help``, ``--version``, ``config show`` and its refusals) never pays for importing torch.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from lunar_dqn.version import __version__

_LAZY = {  # public name -> the module that defines it
    "Config": "lunar_dqn.config", "make_config": "lunar_dqn.config", "make_configs": "lunar_dqn.config",
    "LunarDQNError": "lunar_dqn.errors",
    "Policy": "lunar_dqn.core.policy", "evaluate": "lunar_dqn.core.evaluate", "load": "lunar_dqn.io.checkpoint",
    "TrainResult": "lunar_dqn.apps.train", "resume": "lunar_dqn.apps.train", "train": "lunar_dqn.apps.train",
}

__all__ = ["Config", "LunarDQNError", "Policy", "TrainResult", "evaluate", "load", "make_config",
           "make_configs", "resume", "train", "__version__"]

if TYPE_CHECKING:
    from lunar_dqn.apps.train import TrainResult, resume, train
    from lunar_dqn.config import Config, make_config, make_configs
    from lunar_dqn.core.evaluate import evaluate
    from lunar_dqn.core.policy import Policy
    from lunar_dqn.errors import LunarDQNError
    from lunar_dqn.io.checkpoint import load


def __getattr__(name: str) -> Any:
    """``lunar_dqn.train`` etc.: import the defining module on first use (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'lunar_dqn' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
