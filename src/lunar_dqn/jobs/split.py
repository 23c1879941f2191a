"""A population's run cut into shares of agents and shares merged back: the one pair.

:func:`split_run` writes the run that some of a finished population's agents would have had on
their own (an experiment files each agent as a run of its own); :func:`merge_runs` is its
inverse for the files of shares trained apart (``train --workers``). Both keep an agent's rows,
weights and test exactly: an agent's run depends only on its own config and seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lunar_dqn import rundir
from lunar_dqn.config import Config

LOGS = (rundir.EPISODES, rundir.EVALUATIONS)


def split_run(source: Path, start: int, stop: int, dest: Path) -> None:
    """Write to ``dest`` the run of agents ``start..stop-1`` of the finished run ``source``, as they
    would have had it alone (agent columns from 0): config.yaml, the CSV logs, test.json, the model
    file and the learning curve."""
    from lunar_dqn.checkpoint import load_model, save_model
    from lunar_dqn.plots import learning_curve

    dest.mkdir(parents=True, exist_ok=True)
    configs = rundir.load_configs(source)
    rundir.save_configs(dest, configs[start:stop])
    for name in LOGS:
        rundir.split_csv(source / name, dest / name, start, stop)
    test = rundir.read_test(source)
    agents = [dict(entry, agent=entry["agent"] - start) for entry in test["agents"][start:stop]]
    rundir.write_json(dest / rundir.TEST, {"wall_s": test["wall_s"], "population_size": len(configs),
                                           "agents": agents})
    theta, sizes, _ = load_model(source / rundir.MODEL)
    save_model(dest / rundir.MODEL, theta[start:stop].clone(), sizes, configs[start:stop])
    learning_curve(dest / rundir.EPISODES, dest / rundir.CURVE)


def merge_runs(dest: Path, sources: Sequence[Path], offsets: Sequence[int],
               configs: Sequence[Config]) -> tuple[dict[str, int], dict[str, Any]]:
    """The inverse of :func:`split_run`: write to ``dest`` the CSV logs and the model file of the
    runs ``sources`` (agents shifted by each one's offset, rows in a one-process run's order) for
    the population ``configs``; returns each log's length in bytes and the merged test, which the
    caller writes last (a run is complete once test.json exists)."""
    import torch

    from lunar_dqn.checkpoint import load_model, save_model

    envs = configs[0].num_envs
    sizes = {name: rundir.merge_csv(dest / name, [s / name for s in sources], offsets, envs) for name in LOGS}
    models = [load_model(s / rundir.MODEL) for s in sources]
    save_model(dest / rundir.MODEL, torch.cat([m[0] for m in models]), models[0][1], list(configs))
    tests = [rundir.read_test(s) for s in sources]
    agents = [dict(entry, agent=offset + entry["agent"])
              for t, offset in zip(tests, offsets, strict=True) for entry in t["agents"]]
    return sizes, {"wall_s": max(t["wall_s"] for t in tests), "agents": agents}
