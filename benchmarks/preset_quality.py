"""How good and how fast is a preset? Trains it over several seeds as one population and reports,
per seed, the first periodic greedy evaluation with a mean >= 200 (env steps and wall seconds),
the final test (trials x episodes, greedy, unseen seeds), and the IQM over seeds with a 95%
bootstrap interval. Appends the table, the command and the machine to docs/benchmarks.md.

    python benchmarks/preset_quality.py --preset default --seeds 5
"""

from __future__ import annotations

import argparse
import time
from datetime import date
from pathlib import Path

import numpy as np
import torch
from _report import command_line, machine, publish

import lunar_dqn
from lunar_dqn import rundir
from lunar_dqn.config import parse_overrides
from lunar_dqn.stats import SOLVED_AT, bootstrap_ci, iqm


def first_solve(run: Path, agent: int) -> tuple[int | None, float | None]:
    """(env_steps, training seconds) at the first evaluation of ``agent`` with mean_reward >= 200;
    the seconds exclude those spent in the evaluations themselves."""
    ev = rundir.read_evaluations(run).get(agent)
    hit = np.nonzero(ev["mean_reward"] >= SOLVED_AT)[0] if ev else []
    if not len(hit):
        return None, None
    return int(ev["env_steps"][hit[0]]), float(ev["wall_s"][hit[0]] - ev["eval_s"][hit[0]])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="default")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--out", default=None, help="run directory (default: a fresh one under /tmp)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: every core)")
    parser.add_argument("--no-docs", action="store_true", help="print only, do not append to docs/benchmarks.md")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    overrides = {"eval_every": 10_000, "eval_episodes": 100, **parse_overrides(args.overrides)}
    config = lunar_dqn.make_config(args.preset, overrides=overrides)
    out = Path(args.out or f"/tmp/lunar-dqn-bench/{args.preset}-{int(time.time())}")
    started = time.monotonic()
    result = lunar_dqn.train(config, out, seeds=args.seeds, workers=args.workers)
    wall = time.monotonic() - started
    lines = ["| seed | first eval >= 200: env steps | training s (population) | final test mean | >= 200 share |",
             "| --- | --- | --- | --- | --- |"]
    means = []
    for k, test in enumerate(result.tests):
        steps, secs = first_solve(out, k)
        mean = test["mean"] if test else float("nan")
        means.append(mean)
        share = f"{100 * test['share_at_least_200']:.1f}%" if test else "diverged"
        lines.append(f"| {config.seed + k} | {steps if steps else 'never'} | {f'{secs:.0f}' if secs else '-'} | "
                     f"{mean:.1f} | {share} |")
    means_arr = np.array(means)
    lo, hi = bootstrap_ci(means_arr)
    t0 = next((t for t in result.tests if t), None)
    summary = (f"Final test ({t0['trials']} x {t0['episodes_per_trial']} greedy episodes, epsilon {t0['epsilon']:g}, "
               f"unseen seeds): IQM {iqm(means_arr):.1f}, 95% bootstrap CI [{lo:.1f}, {hi:.1f}] "
               f"over {len(means)} seeds; "
               f"whole run (training of all seeds as one population, evaluations, test) {wall:.0f} s.")
    cmd = command_line()
    block = "\n".join([
        f"## Preset quality: `{args.preset}`, {args.seeds} seeds ({date.today().isoformat()})", "",
        f"Command: `{cmd}`  ",
        f"Machine: {machine()}, {args.threads} thread(s); "
        f"evaluation every {config.eval_every} env steps over {config.eval_episodes} greedy episodes.", "",
        *lines, "", summary, "", ""])
    publish(block, not args.no_docs)


if __name__ == "__main__":
    main()
