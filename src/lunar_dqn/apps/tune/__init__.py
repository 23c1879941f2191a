"""Hyperparameter search with Optuna, its trials trained as populations.

    from lunar_dqn.apps.tune import load_tune_spec, run_study, report
    summary = run_study("my_spec.yaml", "tune/lr", trials=24, population_size=12)
    report("tune/lr")            # best.yaml, trials.csv, report.md, report.html, figures/

Optuna is an optional dependency (``pip install 'lunar-dqn[tune]'``); it is imported on use.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from lunar_dqn.apps.tune.spec import TuneSpec, TuneSpecError, load_tune_spec, parse_tune_spec
from lunar_dqn.apps.tune.study import StudySummary, run_study

__all__ = ["StudySummary", "TuneSpec", "TuneSpecError", "load_tune_spec", "parse_tune_spec", "report", "run_study"]


def report(out: str | Path, storage: str | None = None, say: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Write DIR/best.yaml, trials.csv, report.md, report.html and figures/ for the study in ``out``
    (see :func:`lunar_dqn.apps.tune.reporting.report`)."""
    from lunar_dqn.apps.tune.reporting import report as write_report

    return write_report(out, storage, say)
