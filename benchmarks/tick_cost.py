"""The clock's side of a study of env steps to solve: each trial's cost of one env step, measured.

A study with the objective ``steps_to_solve`` is not timed on the machine's busy clock; this
script puts the seconds beside it. For every completed trial of a tuning directory it trains one
agent alone (K = 1, one thread, the compiled step as the trial had it) on the trial's config for
``learning_starts`` + 1,000 + ``--steps`` env steps without evaluations and measures the wall time
per env step over the last ``--steps``, from the episode log's clock (the step's build and warm-up
excluded): :func:`lunar_dqn.apps.tune.clock.us_per_env_step`, which the tuner's ``clock_to_solve``
objective runs after every trial. The modelled seconds to solve are the trial's IQM of env steps to
solve times that cost: what one agent alone would take, the number ``time_to_solve.py`` then
measures for the winner. Trials measured one after another, in one process, on a quiet machine.

    python benchmarks/tick_cost.py runs/tune-tick                # all completed trials
    python benchmarks/tick_cost.py runs/tune-tick --top 6        # the 6 fewest env steps to solve
"""

from __future__ import annotations

import argparse
import sys
from datetime import date
from pathlib import Path

import torch
from _report import command_line, machine, publish

from lunar_dqn.apps.tune.clock import us_per_env_step
from lunar_dqn.apps.tune.storage import default_storage, import_optuna, read_meta, spec_of


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tuning_dir", type=Path)
    parser.add_argument("--steps", type=int, default=10_000,
                        help="env steps timed in each training (after learning_starts + 1,000)")
    parser.add_argument("--top", type=int, default=None,
                        help="measure only the N trials with the fewest env steps to solve (IQM); a trial that "
                             "needs twice the steps of the best would have to cost under half as much to win")
    parser.add_argument("--no-docs", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    meta = read_meta(args.tuning_dir)
    spec = spec_of(meta)
    optuna = import_optuna()
    study = optuna.load_study(study_name=spec.name, storage=meta.get("storage") or default_storage(args.tuning_dir))
    if "steps_to_solve" not in spec.objectives:
        raise SystemExit(f"tick_cost: study {spec.name} has no steps_to_solve objective")
    column = spec.objectives.index("steps_to_solve")
    trials = sorted((t for t in study.get_trials(deepcopy=False) if t.state.name == "COMPLETE"),
                    key=lambda t: t.values[column])[:args.top]
    rows = []
    for trial in trials:
        values = spec.decode(trial.params)
        config = spec.config(values, dict(meta.get("set") or {}))
        cost = us_per_env_step(config, args.steps)
        steps = trial.values[column]
        solved = sum(v < 2 * config.budget[1] for v in trial.user_attrs["seed_values"]["steps_to_solve"])
        rows.append((steps * cost / 1e6, trial.number, values, steps, solved, cost))
        print(f"trial {trial.number}: {cost:.0f} µs per env step", file=sys.stderr, flush=True)
    rows.sort()
    lines = ["| trial | values | seeds solved | IQM env steps to solve | µs per env step (K = 1) | "
             "modelled s to solve |", "| --- | --- | --- | --- | --- | --- |"]
    for seconds, number, values, steps, solved, cost in rows:
        shown = ", ".join(f"{k} {v}" for k, v in values.items())
        lines.append(f"| {number} | {shown} | {solved}/{spec.seeds} | {steps:,.0f} | {cost:,.0f} | {seconds:,.0f} |")
    block = "\n".join([
        f"## The clock's side of study {spec.name} ({date.today().isoformat()})", "",
        f"Command: `{command_line()}`  ",
        f"Machine: {machine()}, one thread, one training at "
        f"a time. Each trial's config trained alone for {args.steps:,} env steps without evaluations; the cost is "
        "the wall time per env step after learning started (the compiled step's build excluded). Modelled "
        "seconds: the study's IQM of env steps to solve (never solved: twice the budget) times that cost. "
        f"Rows by modelled seconds{f'; the {args.top} trials of fewest env steps only' if args.top else ''}.",
        "", *lines, "", ""])
    publish(block, not args.no_docs)


if __name__ == "__main__":
    main()
