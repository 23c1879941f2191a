"""`lunar-dqn tune SPEC --out DIR ...` and `lunar-dqn tune report DIR`: parse, call, print.

:func:`add_command` registers ``tune`` on the main parser; :data:`COMMANDS` maps it to its function
(errors are LunarDQNError, which the main CLI prints on one line with exit code 2).
"""

from __future__ import annotations

import argparse
from typing import Any

from lunar_dqn.config import DEVICES, parse_overrides
from lunar_dqn.experiments.runner import BACKENDS
from lunar_dqn.experiments.specs import format_value
from lunar_dqn.tune.spec import TuneSpecError
from lunar_dqn.tune.study import DEFAULT_POPULATION

EXIT_INTERRUPTED = 130


def add_command(subparsers: Any) -> None:
    """Register ``tune`` on the main parser's subparsers."""
    t = subparsers.add_parser(
        "tune", help="hyperparameter search with Optuna, trials trained as populations; `tune report DIR`",
        description="lunar-dqn tune SPEC --out DIR [options] runs (or continues) a study; "
                    "lunar-dqn tune report DIR writes its report.")
    t.add_argument("spec", metavar="SPEC|report", help="a tuning spec YAML file, or the word report")
    t.add_argument("dir", nargs="?", metavar="DIR", help="after report: the tuning directory")
    t.add_argument("--out", metavar="DIR", help="the tuning directory (a rerun continues the study in it)")
    t.add_argument("--trials", type=int, metavar="N", help="trials the study should hold (default: the spec's)")
    t.add_argument("--population-size", type=int, default=DEFAULT_POPULATION, metavar="K",
                   help=f"the most trials trained together as one population, S seeds each (default "
                        f"{DEFAULT_POPULATION})")
    t.add_argument("--workers", type=int, default=1, metavar="W",
                   help="populations trained at once: local processes or Ray tasks (default 1: in this process)")
    t.add_argument("--backend", choices=BACKENDS, default="local",
                   help="local: this machine; ray: Ray tasks (pip install 'lunar-dqn[ray]')")
    t.add_argument("--address", metavar="RAY_ADDRESS", help="a Ray cluster to use (default: start a local Ray)")
    t.add_argument("--seeds", type=int, metavar="S", help="seeds per trial instead of the spec's")
    t.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key in every trial (repeatable), e.g. --set env_steps=50000")
    t.add_argument("--device", choices=DEVICES, help="cpu, cuda or auto for every trial (config key device)")
    t.add_argument("--storage", metavar="URL", help="the study's SQLAlchemy URL (default sqlite:///DIR/study.db)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")


def cmd_tune(args: argparse.Namespace) -> int:
    if args.spec == "report":
        if args.dir is None:
            raise TuneSpecError("give the tuning directory: lunar-dqn tune report DIR")
        from lunar_dqn.tune import report

        written = report(args.dir, args.storage)
        print(f"wrote {written['markdown']}, {written['html']} and {written['trials_csv']} "
              f"({len(written['figures'])} figures)" + (f"; best config: {written['best']}" if written["best"] else ""))
        return 0
    if args.dir is not None:
        raise TuneSpecError(f"unexpected argument {args.dir!r}: write lunar-dqn tune SPEC --out DIR")
    if args.out is None:
        raise TuneSpecError("give the tuning directory: lunar-dqn tune SPEC --out DIR")
    from lunar_dqn.tune import run_study

    overrides = parse_overrides(args.overrides)
    if args.device is not None:
        overrides["device"] = args.device
    from lunar_dqn.progress import ProgressDisplay

    display: list[ProgressDisplay] = []  # made at the first update, when the study's total is known

    def show(update: dict[str, Any]) -> None:
        if not display:
            display.append(ProgressDisplay(update["total"], "trial", not args.no_progress, desc="tune", decimals=1))
        display[0].update(update["done"], {"best": update["best"]} if update["best"] is not None else None)

    try:
        summary = run_study(args.spec, args.out, trials=args.trials, population_size=args.population_size,
                            workers=args.workers, backend=args.backend, seeds=args.seeds, overrides=overrides,
                            storage=args.storage, address=args.address, progress=show)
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
