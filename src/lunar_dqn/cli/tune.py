"""`lunar-dqn tune run SPEC --out DIR ...` and `lunar-dqn tune report DIR`: parse, call, print
(:func:`add_command` and :data:`COMMANDS` as in :mod:`lunar_dqn.cli.experiment`).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from lunar_dqn.apps.specfile import DEFAULT_POPULATION, format_value
from lunar_dqn.cli import options
from lunar_dqn.cli.options import EXIT_INTERRUPTED, WORKERS_HELP, all_cores_unless, set_overrides

OLD_FORM_NOTE = "note: `lunar-dqn tune SPEC` is now `lunar-dqn tune run SPEC` (the old form still works)"


def add_command(subparsers: Any) -> None:
    """Register ``tune run`` and ``tune report`` on the main parser's subparsers."""
    t = subparsers.add_parser("tune", help="hyperparameter search with Optuna, trials trained as populations: run, "
                                           "report")
    tsub = t.add_subparsers(dest="tune_command", required=True, parser_class=type(t))
    r = tsub.add_parser("run", help="run (or continue) a study: rerun the same command to go on after a stop",
                        description="Run a tuning study from SPEC into DIR, or continue the one in DIR: finished "
                                    "trials are kept, the trials that were running are retried once. A changed "
                                    "spec, --seeds or --set on the same DIR is refused, naming what changed.")
    r.add_argument("spec", metavar="SPEC", help="a tuning spec YAML file")
    r.add_argument("--out", metavar="DIR", required=True,
                   help="the tuning directory (a rerun continues the study in it)")
    r.add_argument("--trials", type=int, metavar="N", help="trials the study should hold (default: the spec's)")
    options.add_population_size(r, DEFAULT_POPULATION, "trials, S seeds each,")
    options.add_workers(r, f"populations trained at once, as local {WORKERS_HELP[:1].lower() + WORKERS_HELP[1:]} "
                           "or Ray tasks; 1: in this process", metavar="W")
    options.add_backend(r, "this machine")
    r.add_argument("--seeds", type=int, metavar="S", help="seeds per trial instead of the spec's")
    options.add_set(r, "override a config key in every trial (repeatable), e.g. --set env_steps=50000")
    options.add_device(r, "for every trial")
    r.add_argument("--storage", metavar="URL", help="the study's SQLAlchemy URL (default sqlite:///DIR/study.db)")
    options.add_no_progress(r)
    rep = tsub.add_parser("report", help="write DIR's report from the study's trials so far",
                          description="Write DIR/best.yaml (the best trial's config, for train --config), "
                                      "DIR/trials.csv, DIR/report.md, a self-contained DIR/report.html and "
                                      "DIR/figures/ (history, importances, slices) from the trials finished so far.")
    rep.add_argument("out", metavar="DIR", help="the tuning directory given to tune run --out")
    rep.add_argument("--storage", metavar="URL", help="the study's SQLAlchemy URL if not the one DIR records")


def upgrade_argv(argv: list[str]) -> list[str]:
    """``tune SPEC --out DIR ...`` (the old form) as ``tune run SPEC --out DIR ...``, with a note
    on stderr; any other arguments unchanged."""
    if len(argv) > 1 and argv[0] == "tune" and argv[1] not in ("run", "report") and not argv[1].startswith("-"):
        print(OLD_FORM_NOTE, file=sys.stderr)
        return [argv[0], "run", *argv[1:]]
    return argv


def cmd_tune(args: argparse.Namespace) -> int:
    if args.tune_command == "report":
        from lunar_dqn.apps.tune import report

        def say(text: str) -> None:
            print(f"tune report: {text}", file=sys.stderr, flush=True)

        written = report(args.out, args.storage, say)
        print(f"wrote {written['markdown']}, {written['html']} and {written['trials_csv']} "
              f"({len(written['figures'])} figures)" + (f"; best config: {written['best']}" if written["best"] else ""))
        return 0
    from lunar_dqn.apps.tune import run_study

    overrides = set_overrides(args)
    from lunar_dqn.apps.terminal import BATCH_ETA_AFTER, ProgressDisplay
    from lunar_dqn.core import stopping

    display: list[ProgressDisplay] = []  # made at the first update, when the study's total is known

    def show(update: dict[str, Any]) -> None:
        if not display:
            display.append(ProgressDisplay(update["total"], "trial", not args.no_progress, desc="tune", decimals=1,
                                           eta_after=BATCH_ETA_AFTER))
        if update.get("note"):  # a compile: said once, no progress in it
            display[0].note(update["note"])
            return
        display[0].update(update["done"], {"best": update["best"]} if update["best"] is not None else None)

    try:
        with stopping.acknowledge(not args.no_progress):
            summary = run_study(args.spec, args.out, trials=args.trials, population_size=args.population_size,
                                workers=all_cores_unless(args.workers), backend=args.backend, seeds=args.seeds,
                                overrides=overrides, storage=args.storage, address=args.address, progress=show)
    finally:
        if display:
            display[0].close()
    retried = f"; retried {len(summary.retried)} interrupted" if summary.retried else ""
    print(f"{args.out}: {len(summary.told)} trials run now, {summary.trials} in the study{retried} "
          f"({summary.wall_s:.0f} s); storage {summary.storage}")
    if summary.best is not None:
        values = ", ".join(f"{v:.4g}" for v in summary.best["values"])
        params = ", ".join(f"{k}={format_value(v)}" for k, v in summary.best["params"].items())
        print(f"best trial {summary.best['number']}: {values}  ({params}); config: {args.out}/best.yaml")
    if summary.interrupted:
        print("interrupted: finished trials are kept; rerun the same command to go on (the trials that were "
              "running are retried once)")
        return EXIT_INTERRUPTED
    print(f"report: lunar-dqn tune report {args.out}")
    return 0


COMMANDS = {"tune": cmd_tune}
