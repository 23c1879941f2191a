"""Both cores for one training, and a population as insurance: steady-state env steps per second
of the default preset's training (no evaluations, no stop, a 1-episode test), measured side by
side in one run, each setting in a fresh process, the settings alternating round by round.

* the training envs in one process or two (``LUNAR_DQN_ENV_PROCESSES`` 1 or 2: the helper steps
  the odd slots while this process steps the even ones), at E = 8, 16 and 32 envs per agent;
* K = 1, 2 and 4 agents in one population in one process (what ``train --seeds K
  --until-first-solved`` costs per env step of each agent).

    python benchmarks/both_cores.py --rounds 2 --steps 20000
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

from _report import command_line, machine, publish

TITLE = "Both cores for one training, and K agents in one process"
CHILD = """
import json, sys, tempfile, lunar_dqn
k, e, steps = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
config = lunar_dqn.make_config("default", overrides=dict(num_envs=e, env_steps=steps, eval_every=0,
    stop_when_solved=False, test_trials=1, test_episodes=1))
with tempfile.TemporaryDirectory() as out:
    r = lunar_dqn.train(config, out + "/run", seeds=k, workers=1, progress=None)
print(json.dumps({"steps": sum(r.env_steps), "s": r.wall_s - r.compile_s}))
"""


def rate(k: int, e: int, processes: int, steps: int) -> float:
    """Env steps per second of all ``k`` agents together, training alone in a fresh process."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "LUNAR_DQN_ENV_PROCESSES": str(processes)}
    done = subprocess.run([sys.executable, "-c", CHILD, str(k), str(e), str(steps)], capture_output=True,
                          text=True, env=env, check=True)
    out = json.loads(done.stdout.strip().splitlines()[-1])
    return out["steps"] / out["s"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--steps", type=int, default=20_000, help="env steps per agent")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    settings = [(1, e, p) for e in (8, 16, 32) for p in (1, 2)] + [(2, 8, 1), (4, 8, 1)]
    rates: dict[tuple[int, int, int], list[float]] = {s: [] for s in settings}
    for _ in range(args.rounds):
        for s in settings:
            rates[s].append(rate(*s, args.steps))
            print(s, round(rates[s][-1]), flush=True)
    med = {s: statistics.median(v) for s, v in rates.items()}
    lines = [f"## {TITLE}", "", f"`{command_line()}` on {machine()}; the median of {args.rounds} rounds, each "
             "setting in a fresh process (training only: wall minus the compiled step's build, a 1-episode test).",
             "", "| agents K | envs per agent E | env processes | env steps/s (all agents) | per agent | "
             "ratio to one process, K = 1 |", "| --- | --- | --- | --- | --- | --- |"]
    for k, e, p in settings:
        base = med[(1, e, 1)] if k == 1 else med[(1, 8, 1)]
        lines.append(f"| {k} | {e} | {p} | {med[(k, e, p)]:,.0f} | {med[(k, e, p)] / k:,.0f} | "
                     f"{med[(k, e, p)] / base:.2f} |")
    publish("\n".join(lines), write=not args.no_write)


if __name__ == "__main__":
    main()
