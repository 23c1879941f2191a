"""Add the test's episode lengths to test.json files written before the test kept them.

The final test is a pure function of the tested weights (fixed seeds, ε as recorded), so replaying
it from a run's ``model.safetensors`` gives the same episodes. For each run directory given, this
replays the test of its one agent, checks that every episode's reward equals the one test.json
holds (to its 4 stored decimals), and only then adds ``lengths``, ``time_limit`` and
``at_time_limit`` to it; a mismatch, a missing model or a population is refused and the file is
left as it was. The reproduction's committed runs keep no model, so this runs where they were
trained::

    python tools/backfill_test_lengths.py docs/reproduction/runs/*
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from lunar_dqn.core import runtime
from lunar_dqn.core.evaluate import Evaluator, in_flight, test_seeds
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load


def backfill(run: Path) -> str:
    """One line on what was done to ``run``."""
    data = rundir.read_test(run)
    if len(data["agents"]) != 1:
        return f"{run}: skipped (a population)"
    agent = data["agents"][0]
    if "rewards" not in agent:
        return f"{run}: skipped (not tested)"
    if "lengths" in agent:
        return f"{run}: has lengths already"
    if not (run / rundir.MODEL).is_file():
        return f"{run}: skipped (no {rundir.MODEL} here)"
    policy = load(run, agent=0)
    trials, episodes = agent["trials"], agent["episodes_per_trial"]
    seeds = test_seeds(trials, episodes, agent["test_seed"]).reshape(-1)
    evaluator = Evaluator(policy.config.env_id, policy.config.env_kwargs, 1, in_flight(episodes))
    try:
        rewards, lengths = evaluator.run(policy.batched_q, seeds, agent["epsilon"])
        limit = evaluator.pool.limit
    finally:
        evaluator.close()
    replayed = np.round(rewards[0].reshape(trials, episodes), 4)
    if not np.array_equal(replayed, np.asarray(agent["rewards"])):
        return f"{run}: refused (the replayed test differs from test.json: not the weights it tested)"
    lengths = lengths[0].reshape(trials, episodes)
    agent["lengths"] = [[int(x) for x in row] for row in lengths]
    if limit is not None:
        agent["time_limit"] = int(limit)
        agent["at_time_limit"] = float((lengths >= limit).mean())
    rundir.write_json(run / rundir.TEST, data)
    return f"{run}: lengths added (mean {lengths.mean():.0f}, at the time limit {agent.get('at_time_limit', 0):.1%})"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run directories")
    args = parser.parse_args()
    runtime.apply_threads()
    refused = 0
    for run in args.runs:
        line = backfill(run)
        refused += "refused" in line
        print(line, flush=True)
    return 1 if refused else 0


if __name__ == "__main__":
    sys.exit(main())
