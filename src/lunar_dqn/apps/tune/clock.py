"""The clock's side of a study: one agent's cost of an env step on this machine, measured.

``clock_to_solve`` (a tuning objective, :mod:`lunar_dqn.apps.tune.spec`) is a seed's env steps to solve
times this cost, so that a study run in populations, beside other work, still ranks its trials by
the seconds one agent alone would take: the cost is measured by a short training of the trial's
config alone (K = 1, no evaluations, the trial's way of stepping: compiled or eager), from the
episode log's clock between ``learning_starts`` + 1,000 env steps and the end (the compiled
step's build and the warm-up excluded).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from lunar_dqn.config import Config
from lunar_dqn.io import rundir

CALIBRATION_STEPS = 6_000  # env steps timed after learning_starts + 1,000


def us_per_env_step(config: Config, steps: int | None = None) -> float:
    """Wall µs per env step of one agent alone training ``config`` for ``learning_starts`` +
    1,000 + ``steps`` (default :data:`CALIBRATION_STEPS`) env steps, timed over the last ``steps``."""
    from lunar_dqn.apps.train import train

    timed = CALIBRATION_STEPS if steps is None else steps
    total = config.learning_starts + 1_000 + timed
    trial = config.replace(env_steps=total, episodes=None, eval_every=0, test_trials=1, test_episodes=1,
                           checkpoint_every=0, stop_mean_reward=None, capture_video=False)
    with tempfile.TemporaryDirectory() as tmp:
        train(trial, Path(tmp) / "run")
        log = rundir.read_episodes(Path(tmp) / "run")[0]
    env_steps, wall = np.asarray(log["env_steps"]), np.asarray(log["wall_s"])
    keep = np.nonzero(env_steps >= config.learning_starts + 1_000)[0]
    if len(keep) < 2:
        raise ValueError(f"a calibration of {timed} env steps ended too few episodes to time; give more steps")
    first, last = keep[0], keep[-1]
    return 1e6 * float(wall[last] - wall[first]) / float(env_steps[last] - env_steps[first])
