"""Experiments: specs (the paper's grids as YAML), grouping into populations, backends, report.

    from lunar_dqn.apps.experiments import load_spec, run_experiments, write_report
    spec = load_spec("gamma")
    run_experiments([spec], "experiments/gamma")         # resumable; skips completed runs
    write_report("experiments/gamma")                    # report.md, report.html, figures/
"""

from lunar_dqn.apps.experiments.specs import Run, Spec, load_spec, paper_names, shipped_names
from lunar_dqn.apps.specfile import SpecError

__all__ = ["Run", "Spec", "SpecError", "load_spec", "shipped_names", "paper_names", "run_experiments", "plan",
           "write_report"]


def __getattr__(name: str):  # the runner and the report import torch / matplotlib: load them on use
    if name in ("run_experiments", "plan"):
        from lunar_dqn.apps.experiments import runner

        return getattr(runner, name)
    if name == "write_report":
        from lunar_dqn.apps.experiments.report import write_report

        return write_report
    raise AttributeError(name)
