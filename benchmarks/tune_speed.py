"""Tuning the default preset for time to solve: reads an experiment of variants run by the
project's own runner (benchmarks/specs/tune_speed.yaml), and measures each variant's training
cost per env step side by side in this invocation (one agent, one thread), giving steps and
projected training seconds to a first greedy evaluation >= 200. Appends the table to
docs/benchmarks.md.

    lunar-dqn experiment run benchmarks/specs/tune_speed.yaml --out runs/tune-speed --workers 1
    python benchmarks/tune_speed.py runs/tune-speed
"""

from __future__ import annotations

import argparse
from datetime import date
from pathlib import Path

import numpy as np
import torch
from _report import command_line, machine, publish
from throughput import training_steps_per_s

from lunar_dqn.apps.experiments.runner import RUNS, read_manifest
from lunar_dqn.core.stats import SOLVED_AT, iqm
from lunar_dqn.io import rundir
from lunar_dqn.training import compiling


def first_solved(run: Path, threshold: float = SOLVED_AT) -> int | None:
    """Env steps of the run's first periodic evaluation with mean >= threshold, or None."""
    ev = rundir.read_evaluations(run).get(0)
    hit = np.nonzero(ev["mean_reward"] >= threshold)[0] if ev else []
    return int(ev["env_steps"][hit[0]]) if len(hit) else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experiment", type=Path, help="the directory given to `lunar-dqn experiment run --out`")
    parser.add_argument("--name", default="tune_speed", help="the experiment's name in that directory")
    parser.add_argument("--steps", type=int, default=3000, help="env steps per cost measurement")
    parser.add_argument("--no-docs", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    entry = read_manifest(args.experiment)["experiments"][args.name]
    variants: dict[str, list[str]] = {}
    for run in entry["runs"]:
        variants.setdefault(run["variant"], []).append(run["id"])
    lines = ["| variant | solved | env steps to first eval >= 200, per seed | median | agent-steps/s (K = 1) | "
             "projected training s to solve (median) | test mean per seed | IQM |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for label, ids in variants.items():
        runs = [args.experiment / RUNS / i for i in ids if (args.experiment / RUNS / i / rundir.TEST).is_file()]
        if not runs:
            continue
        solved = [first_solved(r) for r in runs]
        tests = [rundir.read_test(r)["agents"][0]["mean"] for r in runs]
        config = rundir.load_configs(runs[0])[0]
        # the cost per step the real budget trains at: compiled where `compile: auto` compiles it
        compiled, _ = compiling.resolve_compile([config], torch.device("cpu"))
        rate = training_steps_per_s(config.replace(compile="on" if compiled else "off"), 1, args.steps)
        hit = [s for s in solved if s is not None]
        median = float(np.median(hit)) if hit else float("nan")
        per_seed = ", ".join("never" if s is None else f"{s // 1000}k" for s in solved)
        lines.append(f"| {label} | {len(hit)}/{len(runs)} | {per_seed}"
                     f" | {median / 1000:.0f}k | {rate:,.0f} | {median / rate:.0f} s | "
                     f"{', '.join(f'{t:.0f}' for t in tests)} | {iqm(np.array(tests)):.1f} |")
        print(lines[-1], flush=True)
    title = "Tuning the default for time to solve" + ("" if args.name == "tune_speed" else f": {args.name}")
    block = "\n".join([f"## {title} ({date.today().isoformat()})", "",
                       f"Command: `{command_line()}`  ",
                       f"Machine: {machine()}, 1 thread. "
                       "Runs: 100k env steps, a greedy 100-episode evaluation every 10k (unseen seeds); "
                       "cost measured here over one agent's first steps, eager or compiled as the run's "
                       "budget trains under `compile: auto`; projected seconds = median steps to solve "
                       "/ agent-steps per second (evaluations excluded).", "", *lines, "", ""])
    publish(block, not args.no_docs)


if __name__ == "__main__":
    main()
