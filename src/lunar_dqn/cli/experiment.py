"""`lunar-dqn experiment {list,plan,run,report}` and `lunar-dqn reproduce`: parse, call, print.

:func:`add_commands` registers them on the main parser, :data:`COMMANDS` maps each to its function
(an exit code; errors are LunarDQNError, which the main CLI prints on one line with exit code 2).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from lunar_dqn.apps.experiments import runner
from lunar_dqn.apps.experiments.specs import Spec, load_spec, paper_names, shipped_names
from lunar_dqn.apps.specfile import DEFAULT_POPULATION, SpecError
from lunar_dqn.cli import options
from lunar_dqn.cli.options import EXIT_INTERRUPTED, all_cores_unless, set_overrides


def add_commands(subparsers: Any) -> None:
    """Register ``experiment`` and ``reproduce`` on the main parser's subparsers."""
    e = subparsers.add_parser("experiment", help="the paper's experiments (or your own spec): plan, run, report")
    esub = e.add_subparsers(dest="experiment_command", required=True, parser_class=type(e))
    esub.add_parser("list", help="list the shipped experiment specs")
    p = esub.add_parser("plan", help="print every run and how runs are grouped into populations; runs nothing")
    _spec_args(p)
    p.add_argument("--out", metavar="DIR", help="leave out the runs already complete in DIR")
    r = esub.add_parser("run", help="run an experiment (resumable: rerun the same command to finish it)")
    _spec_args(r)
    r.add_argument("--out", metavar="DIR", required=True, help="the experiment directory")
    _backend_args(r)
    rep = esub.add_parser("report", help="write DIR/report.md and DIR/report.html from the finished runs",
                          description="Write DIR/report.md, a self-contained DIR/report.html and DIR/figures/ from "
                                      "the runs finished so far: per experiment a table (test IQM with a 95% "
                                      "bootstrap interval over seeds, ...), the paper's figures, the winner and a "
                                      "verdict on each claim (holds, does not hold, or cannot tell with the reason: "
                                      "a claim needs at least 3 seeds per variant and intervals clear of each "
                                      "other or of 200).")
    rep.add_argument("out", metavar="DIR", help="the experiment directory given to experiment run or reproduce --out")

    rp = subparsers.add_parser("reproduce", help="run every paper experiment, then write the report")
    rp.add_argument("--out", metavar="DIR", required=True, help="the experiment directory")
    rp.add_argument("--experiments", metavar="A,B",
                    help=f"only these, comma-separated (default: {', '.join(paper_names())})")
    rp.add_argument("--seeds", type=int, metavar="N", help="repeats per variant instead of the paper's")
    _variant_seeds_arg(rp, "with a single --experiments NAME")
    options.add_set(rp, "override a config key in every run (repeatable), e.g. --set episodes=500")
    options.add_population_size(rp, DEFAULT_POPULATION)
    _backend_args(rp)


def _spec_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", metavar="SPEC", help="a shipped experiment (lunar-dqn experiment list) or a spec YAML file")
    p.add_argument("--seeds", type=int, metavar="N", help="repeats per variant instead of the spec's")
    _variant_seeds_arg(p)
    options.add_set(p, "override a config key of the base (repeatable), e.g. --set episodes=500")
    options.add_population_size(p, DEFAULT_POPULATION)
    options.add_workers(p)
    options.add_device(p, "for every run")


def _variant_seeds_arg(p: argparse.ArgumentParser, scope: str = "") -> None:
    p.add_argument("--variant-seeds", dest="variant_seeds", action="append", default=[], metavar="LABEL=N",
                   help="N repeats for the variant LABEL instead of --seeds (repeatable; more seeds where one "
                        f"variant's seeds disagree){', ' + scope if scope else ''}, e.g. --variant-seeds 5e-4=5")


def variant_seeds(items: list[str]) -> dict[str, int]:
    """``["5e-4=5"]`` → ``{"5e-4": 5}`` (a label may hold ``=``: the count is after the last)."""
    out: dict[str, int] = {}
    for item in items:
        label, sep, text = item.rpartition("=")
        if not sep or not label.strip() or not text.strip().isdigit():
            raise SpecError(f"--variant-seeds {item!r} is malformed: write LABEL=N, e.g. --variant-seeds 5e-4=5")
        out[label.strip()] = int(text)
    return out


def _backend_args(p: argparse.ArgumentParser) -> None:
    if not any(a.dest == "workers" for a in p._actions):
        options.add_workers(p)
        options.add_device(p, "for every run")
    options.add_backend(p)
    options.add_no_progress(p)


def cmd_experiment(args: argparse.Namespace) -> int:
    return {"list": cmd_list, "plan": cmd_plan, "run": cmd_run, "report": cmd_report}[args.experiment_command](args)


def cmd_list(args: argparse.Namespace) -> int:
    for name in shipped_names():
        spec = load_spec(name)
        runs = len(spec.variants) * spec.seeds
        tag = "paper" if spec.paper else "ours "
        count = f"{len(spec.variants)} x {spec.seeds} seeds = {runs} runs"
        print(f"{name:14s} {tag} {count:24s} {spec.description or spec.title}")
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    spec = load_spec(args.spec)
    workers = all_cores_unless(args.workers)
    the_plan = runner.plan([spec], args.out, args.seeds, set_overrides(args), args.population_size, workers,
                           variant_seeds(args.variant_seeds))
    _print_plan(the_plan)
    _print_estimate(the_plan, workers)
    return 0


def _print_estimate(the_plan: runner.Plan, workers: int) -> None:
    print(_estimate(the_plan, workers))


def _estimate(the_plan: runner.Plan, workers: int) -> str:
    """The plan's time estimate in words (``estimate: about 39 min of training on 2 workers, ...``)."""
    from lunar_dqn.apps.experiments import estimate

    populations = [[r.config for r in pop] for pop in the_plan.populations]
    seconds = estimate.plan_seconds(populations, workers)
    fewest, most = estimate.test_seconds(populations, workers)
    return (f"estimate: {estimate.describe(seconds)} of training on {workers} worker{'s' if workers != 1 else ''}, "
            f"from the {estimate.SOURCE}; a slower machine takes longer. The tests add "
            f"{estimate.describe(fewest)} (landers that land) to {estimate.describe(most)} (landers that hover "
            f"to the time limit)")


def _print_plan(the_plan: runner.Plan) -> None:
    for exp in the_plan.experiments:
        keys = ", ".join(exp.spec.varied) or "nothing"
        more = "".join(f"; {label}: {n}" for label, n in exp.variant_seeds.items())
        print(f"experiment {exp.spec.name}: {exp.spec.title} ({len(exp.spec.variants)} variants varying {keys}, "
              f"{exp.seeds} seed{'s' if exp.seeds != 1 else ''} each{more})")
        for run in exp.runs:
            budget, n = run.config.budget
            print(f"  {run.id}  {run.variant:28s} seed {run.seed}  ({budget} {n})")
    print("populations (runs trained together in one process):")
    for i, pop in enumerate(the_plan.populations):
        c = pop[0].config
        shape = "/".join(str(h) for h in c.hidden_sizes)
        print(f"  {i:3d}: {len(pop):2d} runs  hidden {shape}, memory {c.memory_size}, batch {c.batch_size}: "
              + " ".join(r.id for r in pop))
    pending = sum(len(p) for p in the_plan.populations)
    shared = the_plan.total - len(the_plan.runs)
    done = len(the_plan.runs) - pending
    notes = []
    if shared:
        notes.append(f"{shared} shared between experiments")
    if done:
        notes.append(f"{done} already complete")
    print(f"{pending} runs in {len(the_plan.populations)} populations" + (f" ({'; '.join(notes)})" if notes else ""))


def cmd_run(args: argparse.Namespace) -> int:
    return _run([load_spec(args.spec)], args, report=False)


def cmd_report(args: argparse.Namespace) -> int:
    from lunar_dqn.apps.experiments.report import write_report

    written = write_report(args.out)
    print(f"wrote {written['markdown']} and {written['html']} ({len(written['figures'])} figures)")
    if written["headline"]:
        print(written["headline"])
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    names = paper_names() if not args.experiments else [n.strip() for n in args.experiments.split(",") if n.strip()]
    if not names:
        raise SpecError("--experiments names no experiment; e.g. --experiments gamma,netsize")
    return _run([load_spec(n) for n in names], args, report=True)


def _run(specs: list[Spec], args: argparse.Namespace, report: bool) -> int:
    from lunar_dqn.core import stopping

    workers = all_cores_unless(args.workers)
    if not args.no_progress and args.backend == "local" and workers >= 1:  # plan's estimate, before it starts
        the_plan = runner.plan(specs, args.out, args.seeds, set_overrides(args), args.population_size, workers,
                               variant_seeds(args.variant_seeds))
        pending = sum(len(p) for p in the_plan.populations)
        if pending:
            groups = len(the_plan.populations)
            print(f"{pending} run{'s' if pending != 1 else ''} to train in {groups} "
                  f"population{'s' if groups != 1 else ''}; "
                  f"{_estimate(the_plan, workers)}", file=sys.stderr, flush=True)
    with stopping.acknowledge(not args.no_progress):
        summary = _run_experiments(specs, args)
    print(f"{args.out}: {len(summary.trained)} runs trained, {len(summary.skipped)} already complete "
          f"({summary.wall_s:.0f} s)")
    if summary.interrupted:
        print("interrupted: completed runs are kept; rerun the same command to finish the rest", file=sys.stderr)
        return EXIT_INTERRUPTED
    if report:
        return cmd_report(argparse.Namespace(out=args.out))
    print(f"report: lunar-dqn experiment report {args.out}")
    return 0


def _run_experiments(specs: list[Spec], args: argparse.Namespace) -> runner.RunSummary:
    return runner.run_experiments(specs, args.out, seeds=args.seeds, overrides=set_overrides(args),
                                  variant_seeds=variant_seeds(args.variant_seeds), backend=args.backend,
                                  workers=all_cores_unless(args.workers), address=args.address,
                                  population_size=args.population_size, progress=not args.no_progress)


COMMANDS = {"experiment": cmd_experiment, "reproduce": cmd_reproduce}
