"""Train the candidates for the pretrained lander: six agents of the `default` preset with a
longer budget, in one population (each agent's run equals its training alone, so any one of them
is reproduced by `lunar-dqn train` with its own --set values, printed below).

    python tools/train_pretrained.py runs/pretrained-candidates
    python tools/package_pretrained.py runs/pretrained-candidates
"""

from __future__ import annotations

import sys

import lunar_dqn

BUDGET = {"env_steps": 400_000, "eval_every": 10_000, "eval_episodes": 100}
CANDIDATES = [
    {"seed": 21},
    {"seed": 22, "learning_rate": 5e-4, "epsilon_min": 0.05},
    {"seed": 23, "learning_rate": 5e-4, "epsilon_min": 0.05},
    {"seed": 24, "learning_rate": 2.5e-4, "epsilon_min": 0.05},
    {"seed": 25, "learning_rate": 2.5e-4, "epsilon_min": 0.05},
    {"seed": 26, "learning_rate": 2.5e-4, "epsilon_min": 0.02, "target_update": 1000},
]


def command(candidate: dict) -> str:
    """The `lunar-dqn train` command that trains this candidate alone."""
    sets = " ".join(f"--set {k}={v}" for k, v in {**BUDGET, **candidate}.items())
    return f"lunar-dqn train --preset default {sets}"


def main(out: str) -> None:
    base = lunar_dqn.make_config("default", overrides=BUDGET)
    for c in CANDIDATES:
        print(command(c))
    lunar_dqn.train([base.replace(**c) for c in CANDIDATES], out)


if __name__ == "__main__":
    main(sys.argv[1])
