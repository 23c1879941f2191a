"""The whole paper on this machine: the projected wall-clock of `lunar-dqn reproduce` from measured
population throughput, and a reduced grid run for real beside its own projection (so the
projection is checked, not assumed). Appends the table to docs/benchmarks.md.

    python benchmarks/paper_time.py --steps 2000 --reduced gamma --reduced-episodes 150

Workload: the paper's grids as shipped (every spec with ``paper: true``), each run the paper's
logged mean of 850k env steps (112 million steps over 132 trainings, shared FACTS), each a
gradient step. Throughput: the `paper` preset at K = 12 (the runner's population size) for each
network size in the grid, each in a fresh process alone, then the two-process efficiency measured
on 256/128 (two fresh processes at once against one alone, before and after the pair).
"""

from __future__ import annotations

import argparse
import multiprocessing
import tempfile
from datetime import date
from pathlib import Path

import torch
from _report import command_line, machine, publish
from throughput import training_steps_per_s

import lunar_dqn
from lunar_dqn.apps.experiments import load_spec, plan, run_experiments, shipped_names
from lunar_dqn.apps.experiments.runner import run_env_steps

STEPS_PER_RUN = 112_000_000 / 132  # the paper's logs: mean env steps per 2000-episode training
# The paper's own figure, not measured here: its 132 logged trainings took about 310 hours
# (read from the logs of its published code; shared FACTS, "The paper's published code").
PAPER_HOURS_FROM_ITS_LOGS = 310


def _rate(hidden: tuple[int, ...], k: int, steps: int) -> float:
    torch.set_num_threads(1)
    # compiled, as the paper's 2000-episode runs are under `compile: auto`
    config = lunar_dqn.make_config("paper").replace(hidden_sizes=hidden, compile="on")
    return training_steps_per_s(config, k, steps)


def _fresh_rates(jobs: list[tuple[tuple[int, ...], int, int]], processes: int = 1) -> list[float]:
    """``_rate`` of each job, each in a fresh spawned process (``processes`` of them at once), so
    that no measurement inherits another's process state (compiled graphs, allocator heap)."""
    with multiprocessing.get_context("spawn").Pool(processes, maxtasksperchild=1) as pool:
        return pool.starmap(_rate, jobs)


def two_process_efficiency(k: int, steps: int) -> tuple[float, float]:
    """(one process alone, two processes at once in total) agent-steps/s for 256/128 at K = k.
    The lone rate is the mean of one run before and one after the pair, each a fresh process like
    the pair's, so that a drift in the machine's speed hits both sides alike."""
    job = ((256, 128), k, steps)
    before = _fresh_rates([job])[0]
    together = sum(_fresh_rates([job, job], processes=2))  # each over its own training
    after = _fresh_rates([job])[0]
    return (before + after) / 2, together


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="env steps per agent per throughput measurement")
    parser.add_argument("--k", type=int, default=12, help="population size measured")
    parser.add_argument("--reduced", default="gamma", help="the experiment run for real, with one seed")
    parser.add_argument("--reduced-episodes", type=int, default=150, help="episodes per run of the reduced grid")
    parser.add_argument("--no-docs", action="store_true")
    args = parser.parse_args()
    specs = [load_spec(n) for n in shipped_names() if load_spec(n).paper]
    grid = plan(specs)
    sizes = sorted({r.config.hidden_sizes for r in grid.runs}, key=lambda h: (len(h), h))
    rates = dict(zip(sizes, _fresh_rates([(h, args.k, args.steps) for h in sizes]), strict=True))
    alone, together = two_process_efficiency(args.k, args.steps)
    efficiency = together / (2 * alone)
    seconds = sum(STEPS_PER_RUN / (rates[r.config.hidden_sizes] * 2 * efficiency) for r in grid.runs)
    lines = ["| network | runs in the grid | agent-steps/s, K = 12, one process |", "| --- | --- | --- |"]
    for h in sizes:
        n = sum(r.config.hidden_sizes == h for r in grid.runs)
        lines.append(f"| {'/'.join(map(str, h))} | {n} | {rates[h]:,.0f} |")
    lines += ["", f"Two processes at once (256/128, K = {args.k}): {together:,.0f} agent-steps/s in total against "
              f"{alone:,.0f} alone, efficiency {efficiency:.2f}.",
              f"Projected `lunar-dqn reproduce` (the paper's grids, {len(grid.runs)} runs x {STEPS_PER_RUN:,.0f} "
              f"env steps, training only, both cores at the measured two-process efficiency {efficiency:.2f}): "
              f"**{seconds / 3600:.1f} h** (target 4 h; the paper's own logs, not measured here: about "
              f"{PAPER_HOURS_FROM_ITS_LOGS} h)."]
    # the reduced grid, for real
    with tempfile.TemporaryDirectory() as tmp:
        spec = load_spec(args.reduced)
        overrides = {"episodes": args.reduced_episodes}
        reduced = plan([spec], seeds=1, overrides=overrides, workers=2)
        summary = run_experiments([spec], tmp, seeds=1, overrides=overrides, workers=2)
        steps = {r.id: run_env_steps(Path(tmp), r.id) for r in reduced.runs}
    predicted = sum(s / (rates[r.config.hidden_sizes] * 2 * efficiency) for r, s in
                    zip(reduced.runs, steps.values(), strict=True))
    lines.append(f"Reduced grid run for real: `{args.reduced}`, 1 seed, {args.reduced_episodes} episodes per run "
                 f"({len(reduced.runs)} runs, {sum(steps.values()):,} env steps): {summary.wall_s:.0f} s measured "
                 f"(training and each run's 10 x 100-episode test) against {predicted:.0f} s projected for its "
                 "training alone.")
    print("\n".join(lines), flush=True)
    block = "\n".join([f"## The whole paper on this machine ({date.today().isoformat()})", "",
                       f"Command: `{command_line()}`  ",
                       f"Machine: {machine()}, "
                       f"1 thread per process; {args.steps} env steps per agent per measurement.", "", *lines, "", ""])
    publish(block, not args.no_docs)


if __name__ == "__main__":
    main()
