"""The command-line options that `train`, `experiment`, `reproduce` and `tune` share, each written
once: ``--set``, ``--workers`` (and its one default: every core), ``--device``, ``--backend`` with
``--address``, ``--population-size`` and ``--no-progress``; and what a command makes of them.
"""

from __future__ import annotations

import argparse
from typing import Any

from lunar_dqn.config import DEVICES, parse_overrides
from lunar_dqn.jobs import BACKENDS, default_workers

EXIT_INTERRUPTED = 130  # 128 + SIGINT: what every command returns when Ctrl-C or SIGTERM stopped it
WORKERS_HELP = "worker processes (default: all cores, as for train)"


def add_set(p: argparse.ArgumentParser, help_text: str) -> None:
    """``--set KEY=VALUE`` (repeatable) into ``args.overrides``."""
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help=help_text)


def add_workers(p: argparse.ArgumentParser, help_text: str = WORKERS_HELP, metavar: str = "N") -> None:
    """``--workers N`` (default None: :func:`all_cores_unless` decides)."""
    p.add_argument("--workers", type=int, metavar=metavar, help=help_text)


def add_device(p: argparse.ArgumentParser, scope: str = "") -> None:
    """``--device {auto,cpu,cuda}``, the config key ``device`` ``scope`` (e.g. "for every run")."""
    p.add_argument("--device", choices=DEVICES, help=f"cpu, cuda or auto{' ' + scope if scope else ''} "
                                                     "(config key device)")


def add_backend(p: argparse.ArgumentParser, local: str = "a process pool on this machine") -> None:
    """``--backend {local,ray}`` and ``--address RAY_ADDRESS``."""
    p.add_argument("--backend", choices=BACKENDS, default="local",
                   help=f"local: {local}; ray: Ray tasks (pip install 'lunar-dqn[ray]')")
    p.add_argument("--address", metavar="RAY_ADDRESS", help="a Ray cluster to use (default: start a local Ray)")


def add_population_size(p: argparse.ArgumentParser, default: int, what: str = "runs") -> None:
    """``--population-size K``: the most ``what`` trained together as one population."""
    p.add_argument("--population-size", type=int, default=default, metavar="K",
                   help=f"the most {what} trained together as one population (default {default})")


def add_no_progress(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def set_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The ``--set`` values, with ``--device`` where given."""
    overrides = parse_overrides(args.overrides)
    if getattr(args, "device", None) is not None:
        overrides["device"] = args.device
    return overrides


def all_cores_unless(workers: int | None) -> int:
    """``--workers`` as given, or every core of this machine: the one default of train, experiment,
    reproduce and tune (train's at most one per agent)."""
    return workers if workers is not None else default_workers()
