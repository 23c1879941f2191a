"""How good and how fast is a preset? Trains it over several seeds as one population and reports,
per seed, the first periodic greedy evaluation with a mean >= 200 (env steps and wall seconds),
the final test (trials x episodes, greedy, unseen seeds), and the IQM over seeds with a 95%
bootstrap interval. Appends the table, the command and the machine to docs/benchmarks.md.
With ``--validate N``, also each seed's tested weights and the shipped lander over the N validation
episodes that chose the shipped lander (``tools/package_pretrained.py``'s rule for replacing it).
With ``--against KEY=VALUE`` (repeatable), also a second arm, the same config with those keys set,
trained on the same seeds after the first, and the paired differences (second − first) per seed with
their mean's 95% bootstrap interval: "better" or "worse" only where that interval excludes 0.

    python benchmarks/preset_quality.py --preset default --seeds 5
    python benchmarks/preset_quality.py --config docs/tuning/tune_strong/best.yaml --seeds 5 --validate 500
    python benchmarks/preset_quality.py --preset default --seeds 5 --set seed=600 --against replay=prioritized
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
from lunar_dqn.config import parse_overrides
from lunar_dqn.core.evaluate import validate
from lunar_dqn.core.stats import SOLVED_AT, bootstrap_ci, iqm
from lunar_dqn.io import rundir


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
    parser.add_argument("--preset", default=None, help="a preset (default: default, or none with --config)")
    parser.add_argument("--config", type=Path, default=None, help="a config file (e.g. a study's best.yaml)")
    parser.add_argument("--validate", type=int, default=0, metavar="N",
                        help="also score each seed's tested weights and the shipped lander on N validation episodes")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--out", default=None, help="run directory (default: a fresh one under /tmp)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: every core)")
    parser.add_argument("--against", action="append", default=[], metavar="KEY=VALUE",
                        help="a second arm: the same config with these keys set (repeatable)")
    parser.add_argument("--no-docs", action="store_true", help="print only, do not append to docs/benchmarks.md")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    overrides = {"eval_every": 10_000, "eval_episodes": 100, **parse_overrides(args.overrides)}
    preset = args.preset or (None if args.config else "default")
    config = lunar_dqn.make_config(preset, args.config, overrides=overrides)
    name = f"`{preset}`" if preset else f"`{args.config}`"
    out = Path(args.out or f"/tmp/lunar-dqn-bench/{preset or args.config.stem}-{int(time.time())}")
    arms = [("", config)]
    if args.against:
        change = parse_overrides(args.against)
        arms.append((", ".join(f"{k}={v}" for k, v in change.items()),
                     lunar_dqn.make_config(preset, args.config, overrides={**overrides, **change})))
        name += f" against {arms[1][0]}"
    blocks, results = [], []
    for label, arm in arms:
        where = out / (label.replace("=", "-").replace(", ", "_") or "base") if args.against else out
        lines, summary, means, steps = _arm(arm, where, args)
        results.append((means, steps))
        blocks += ([f"Arm {label or 'as given'}:", ""] if args.against else []) + [*lines, "", summary, ""]
    if args.against:
        blocks += [_paired(arms[1][0], results[0], results[1], config.seed), ""]
    cmd = command_line()
    block = "\n".join([
        f"## Preset quality: {name}, {args.seeds} seeds ({date.today().isoformat()})", "",
        f"Command: `{cmd}`  ",
        f"Machine: {machine()}, {args.threads} thread(s); "
        f"evaluation every {config.eval_every} env steps over {config.eval_episodes} greedy episodes.", "",
        *blocks, ""])
    publish(block, not args.no_docs)


def _arm(config: lunar_dqn.Config, out: Path, args: argparse.Namespace) -> tuple[list[str], str, np.ndarray, list]:
    """Train ``config`` over ``args.seeds`` seeds into ``out``: (table lines, summary, test means
    per seed, env steps of each seed's first evaluation >= 200 or None)."""
    started = time.monotonic()
    result = lunar_dqn.train(config, out, seeds=args.seeds, workers=args.workers)
    wall = time.monotonic() - started
    validation = validate(lunar_dqn.load(out), args.validate) if args.validate else None
    lines = ["| seed | first eval >= 200: env steps | training s (population) | final test mean | >= 200 share |"
             + (f" validation mean ({args.validate} episodes) |" if args.validate else ""),
             "| --- | --- | --- | --- | --- |" + (" --- |" if args.validate else "")]
    means, solved = [], []
    for k, test in enumerate(result.tests):
        steps, secs = first_solve(out, k)
        solved.append(steps)
        mean = test["mean"] if test else float("nan")
        means.append(mean)
        share = f"{100 * test['share_at_least_200']:.1f}%" if test else "diverged"
        lines.append(f"| {config.seed + k} | {steps if steps else 'never'} | {f'{secs:.0f}' if secs else '-'} | "
                     f"{mean:.1f} | {share} |" + (f" {validation[k]:.1f} |" if validation is not None else ""))
    means_arr = np.array(means)
    lo, hi = bootstrap_ci(means_arr)
    t0 = next((t for t in result.tests if t), None)
    summary = (f"Final test ({t0['trials']} x {t0['episodes_per_trial']} greedy episodes, epsilon {t0['epsilon']:g}, "
               f"unseen seeds): IQM {iqm(means_arr):.1f}, 95% bootstrap CI [{lo:.1f}, {hi:.1f}] "
               f"over {len(means)} seeds; "
               f"whole run (training of all seeds as one population, evaluations, test) {wall:.0f} s.")
    if validation is not None:
        shipped = validate(lunar_dqn.load("pretrained"), args.validate)[0]
        better = [config.seed + k for k, v in enumerate(validation) if v > shipped]
        summary += (f" The shipped lander on the same {args.validate} validation episodes: {shipped:.1f}; "
                    + (f"seeds {better} beat it." if better else "no seed beats it."))
    return lines, summary, means_arr, solved


def paired_verdict(differences: np.ndarray) -> tuple[float, float, float, str]:
    """(mean, 95% bootstrap interval of the mean, verdict) of per-seed differences (second arm −
    first): ``better`` / ``worse`` where the interval excludes 0, else ``cannot tell``."""
    d = np.asarray(differences, np.float64)
    lo, hi = bootstrap_ci(d, statistic=np.mean)
    verdict = "better" if lo > 0 else "worse" if hi < 0 else "cannot tell"
    return float(d.mean()), lo, hi, verdict


def _paired(label: str, first: tuple[np.ndarray, list], second: tuple[np.ndarray, list], seed: int) -> str:
    """The paired comparison's paragraph: test means and seeds solved, second arm against the first."""
    mean, lo, hi, verdict = paired_verdict(second[0] - first[0])
    solved = [sum(s is not None for s in arm[1]) for arm in (first, second)]
    steps = [(a, b) for a, b in zip(first[1], second[1], strict=True) if a is not None and b is not None]
    fewer = (f"; env steps to the first evaluation >= 200 where both solved ({len(steps)} seeds): "
             + ", ".join(f"{a:,} -> {b:,}" for a, b in steps)) if steps else ""
    return (f"Paired, seed by seed from {seed} ({label} − as given): final test mean difference {mean:+.1f}, "
            f"95% bootstrap CI of the mean [{lo:+.1f}, {hi:+.1f}]: **{verdict}**"
            f"{' (the interval includes 0)' if verdict == 'cannot tell' else ''}; seeds solved "
            f"{solved[0]} -> {solved[1]}{fewer}.")


if __name__ == "__main__":
    main()
