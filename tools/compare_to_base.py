"""Check that this tree trains bit for bit as a base commit does: the same episodes.csv and
evaluations.csv rows (wall-clock columns aside), the same test rewards, and the same final
weights and optimizer state (``torch.equal``), over short runs that cover the presets and the
paths a change to the tick can touch: ``default`` (as it was before issue 44, and as it is now,
through its alias ``fast``) and ``paper``, n_step 1 and 3, the paper's "no replay", truncation
bootstrap and terminal, one agent alone and a population, eager and compiled, a memory that
wraps around, a stop at a confirmed solve.

    git worktree add --detach /tmp/tick-base b6924f2
    OMP_NUM_THREADS=1 python tools/compare_to_base.py --base /tmp/tick-base [--only paper-3]

Each run trains in a fresh process with that tree's ``src`` first on the path. Prints one line
per case and exits 0 when every case is identical, 1 otherwise.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parent.parent
SHORT = {"test_trials": 1, "test_episodes": 2, "eval_episodes": 2, "compile": "off"}
# the "default" cases train the default of before issue 44 (one env, 256/128, 3-step returns, no
# stop at a solve), pinned here so that a base commit on either side of it trains the same
# config; a key the base does not know yet is dropped there (the child below), so each must
# be set at the value that trains as the code before it did
OLD_DEFAULT = {"num_envs": 1, "hidden_sizes": [256, 128], "layer_norm": False, "dueling": False, "learning_rate": 1e-3,
               "train_every": 4, "gradient_steps": 4, "n_step": 3, "target_update": 500, "eval_average": 0.0,
               "stop_when_solved": False, "epsilon_steps": None, "confirm_margin": 0.0}
# name: (preset, overrides, seeds); budgets of a few thousand env steps, time limits short
# enough that episodes truncate
CASES: dict[str, tuple[str, dict, int]] = {
    "default-n3-population-wraps": ("default", {"env_steps": 4000, "learning_starts": 500, "memory_size": 1000,
                                                "eval_every": 1000, "env_kwargs": {"max_episode_steps": 150}}, 3),
    "default-n3-terminal": ("default", {"env_steps": 3000, "learning_starts": 300, "truncation": "terminal",
                                        "eval_every": 1500, "env_kwargs": {"max_episode_steps": 120}}, 1),
    "default-n1-bootstrap": ("default", {"env_steps": 3000, "learning_starts": 300, "n_step": 1, "eval_every": 1500,
                                         "env_kwargs": {"max_episode_steps": 120}}, 2),
    "default-n1-terminal": ("default", {"env_steps": 3000, "learning_starts": 300, "n_step": 1,
                                        "truncation": "terminal", "eval_every": 0,
                                        "env_kwargs": {"max_episode_steps": 120}}, 1),
    "paper": ("paper", {"episodes": 16, "env_kwargs": {"max_episode_steps": 200}}, 2),
    "paper-n3": ("paper", {"episodes": 12, "n_step": 3, "env_kwargs": {"max_episode_steps": 200}}, 1),
    "paper-no-replay": ("paper", {"episodes": 12, "memory_size": 32, "batch_size": 32, "learning_starts": 32,
                                  "env_kwargs": {"max_episode_steps": 200}}, 2),
    # today's default regime (fast is its alias on both sides of issue 44's change): 8 envs, a LayerNorm
    # dueling net, averaged evaluation weights, the confirmed stop (a threshold every agent reaches)
    "default-now-stops": ("fast", {"env_steps": 6000, "learning_starts": 500, "eval_every": 2000,
                                   "solve_threshold": -1000.0, "confirm_episodes": 4,
                                   "env_kwargs": {"max_episode_steps": 150}}, 2),
    "default-compiled": ("default", {"env_steps": 2500, "learning_starts": 300, "compile": "on", "eval_every": 1000,
                                     "env_kwargs": {"max_episode_steps": 150}}, 2),
}

CHILD = """
import sys, lunar_dqn
from lunar_dqn.config import make_config
from dataclasses import fields
from lunar_dqn.config import Config
preset, overrides, seeds, out = sys.argv[1], __import__("json").loads(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
known = {f.name for f in fields(Config)}
overrides = {k: v for k, v in overrides.items() if k in known}
lunar_dqn.train(make_config(preset, overrides=overrides), out, seeds=seeds, workers=1)
"""


def train(tree: Path, case: tuple[str, dict, int], out: Path) -> None:
    """Train ``case`` with ``tree``'s code into ``out``, in a fresh process."""
    preset, overrides, seeds = case
    if preset == "default":
        overrides = {**OLD_DEFAULT, **overrides}
    env = {**os.environ, "PYTHONPATH": str(tree / "src"), "OMP_NUM_THREADS": "1"}
    subprocess.run([sys.executable, "-c", CHILD, preset, json.dumps({**SHORT, **overrides}), str(seeds), str(out)],
                   env=env, check=True, stdout=subprocess.DEVNULL)


def rows(path: Path, drop: tuple[str, ...], only: set[str] | None = None) -> list[list[str]]:
    """A CSV's rows without the columns ``drop`` (wall-clock times), and only the columns in
    ``only`` if given (those both trees write: a column one tree added, such as episodes.csv's
    ``env``, is compared only where both have it)."""
    with path.open() as handle:
        table = list(csv.reader(handle))
    keep = [i for i, name in enumerate(table[0]) if name not in drop and (only is None or name in only)]
    return [[row[i] for i in keep] for row in table]


def header(path: Path) -> set[str]:
    with path.open() as handle:
        return set(next(csv.reader(handle)))


def differences(a: Path, b: Path) -> list[str]:
    """What differs between two runs' files (empty when the runs are the same)."""
    from lunar_dqn.io import rundir
    from lunar_dqn.io.checkpoint import load_checkpoint, load_model

    found = []
    for name in ("episodes.csv", "evaluations.csv"):
        both = header(a / name) & header(b / name)
        if rows(a / name, ("wall_s", "eval_s"), both) != rows(b / name, ("wall_s", "eval_s"), both):
            found.append(name)
    tests = [[agent["rewards"] if "rewards" in agent else agent
              for agent in json.loads((run / "test.json").read_text())["agents"]] for run in (a, b)]
    if tests[0] != tests[1]:
        found.append("test.json")
    if not torch.equal(load_model(a / "model.safetensors")[0], load_model(b / "model.safetensors")[0]):
        found.append("model.safetensors")
    learner = [{n: t for n, t in load_checkpoint(run / rundir.CHECKPOINT)[0].items()
                if not n.startswith("memory_")} for run in (a, b)]
    if learner[0].keys() != learner[1].keys() or any(not torch.equal(t, learner[1][n]) for n, t in learner[0].items()):
        found.append("checkpoint (weights, optimizer)")
    return found


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", type=Path, required=True, help="a worktree of the base commit")
    parser.add_argument("--only", nargs="*", choices=sorted(CASES), help="these cases only")
    args = parser.parse_args()
    failed = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.only or CASES:
            runs = Path(tmp) / f"{name}-base", Path(tmp) / f"{name}-this"
            train(args.base, CASES[name], runs[0])
            train(ROOT, CASES[name], runs[1])
            episodes = len(rows(runs[1] / "episodes.csv", ())) - 1
            found = differences(*runs)
            failed += bool(found)
            print(f"{name}: {episodes} episodes, " + (f"DIFFER in {', '.join(found)}" if found else "identical"),
                  flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
