"""The tuning report: DIR/best.yaml, DIR/trials.csv, DIR/report.md, a self-contained DIR/report.html,
and Optuna's matplotlib figures in DIR/figures/ (history, parameter importances, slices, the
Pareto front of two objectives, intermediate values when pruning)."""

from __future__ import annotations

import csv
import io
import json
import math
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from lunar_dqn.apps import reports
from lunar_dqn.apps.specfile import format_value
from lunar_dqn.apps.tune.spec import TuneSpec
from lunar_dqn.apps.tune.storage import BEST, default_storage, import_optuna, open_storage, read_meta, spec_of
from lunar_dqn.io import rundir
from lunar_dqn.io.plots import pyplot, save_figure

TRIALS_CSV = "trials.csv"
FIGURES = "figures"
# below this many complete trials a parameter-importance figure says it ranks nothing yet
IMPORTANCE_MIN_TRIALS = 10


def best_trial(study: Any) -> Any | None:
    """The best complete trial; with two objectives, the one of the Pareto front best on the first."""
    from optuna.trial import TrialState

    if not study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        return None
    if len(study.directions) == 1:
        return study.best_trial
    sign = 1 if study.directions[0].name == "MAXIMIZE" else -1
    return max(study.best_trials, key=lambda t: (sign * t.values[0], -t.number))


def write_best(out: Path, spec: TuneSpec, overrides: dict[str, Any], trial: Any) -> Path:
    """DIR/best.yaml: the full config of ``trial`` (its first seed), as ``train --config`` takes it."""
    config = spec.config(spec.decode(trial.params), overrides)
    values = ", ".join(f"{o} {_num(v)}" for o, v in zip(spec.objectives, trial.values, strict=True))
    seeds = len(trial.user_attrs.get("seeds", [])) or 1
    header = (f"# best trial {trial.number} of tuning study {spec.name}: {values} "
              f"({spec.aggregate.upper()} over {seeds} "
              f"seed{'s' if seeds != 1 else ''})\n# train it: lunar-dqn train --config {out / BEST}\n")
    path = out / BEST
    rundir.write_atomic(path, (header + yaml.safe_dump(config.to_dict(), sort_keys=False)).encode())
    return path


def _num(x: Any) -> str:
    """A number for the report: whole numbers with thousands separators (40,000, not 4e+04),
    others rounded by :func:`format_value` (``2.08e-3``, ``0.986``)."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return ""
    if isinstance(x, float):
        return f"{x:,.0f}" if x.is_integer() and abs(x) >= 1000 else format_value(x)
    return str(x)


def trial_table(study: Any, spec: TuneSpec) -> tuple[list[str], list[list[Any]]]:
    """(header, rows): one row per trial of the database, values as stored (params decoded)."""
    header = ["number", "state", *spec.objectives, *spec.keys, "test_iqm", "tested_seeds", "env_steps",
              "pruned_at", "retry_of", "population", "note"]
    attrs = ("test_iqm", "tested_seeds", "env_steps", "pruned_at", "retry_of", "population")
    rows = []
    for t in study.get_trials(deepcopy=False):
        values = list(t.values) if t.values is not None else [None] * len(spec.objectives)
        params = spec.decode(t.params)
        note = t.user_attrs.get("error") or ("interrupted" if t.user_attrs.get("interrupted") else "")
        rows.append([t.number, t.state.name, *values, *[params.get(k) for k in spec.keys],
                     *[t.user_attrs.get(a) for a in attrs], note])
    return header, rows


def _cell(value: Any) -> str:
    """A CSV cell: floats as Python's shortest exact repr, lists as JSON, None as empty."""
    if value is None:
        return ""
    return json.dumps(value) if isinstance(value, list | tuple | dict) else str(value)


def report(out: str | Path, storage: str | None = None, say: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Write the report of the study in the tuning directory ``out`` (``storage``: the study's
    SQLAlchemy URL if not the one DIR/tune.yaml records); returns what was written: ``{"markdown",
    "html", "trials_csv", "best" (path or None), "figures": [paths]}``. ``say`` is told, once the
    directory checks out, what the seconds of loading Optuna and drawing are for."""
    out = Path(out)
    meta = read_meta(out)
    spec = spec_of(meta)
    url = storage or meta.get("storage") or default_storage(out)
    if say is not None:
        say(f"reading the study {spec.name!r} and drawing its figures (a few seconds)…")
    optuna = import_optuna()
    try:
        study = optuna.load_study(study_name=spec.name, storage=open_storage(url))
    except KeyError:
        from lunar_dqn.errors import RunDirError

        raise RunDirError(f"the storage {url} holds no study {spec.name!r}; run `lunar-dqn tune run SPEC --out DIR` "
                          "first") from None
    header, rows = trial_table(study, spec)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([[_cell(c) for c in row] for row in rows])
    rundir.write_atomic(out / TRIALS_CSV, buffer.getvalue().encode())
    best = best_trial(study)
    best_path = write_best(out, spec, dict(meta.get("set") or {}), best) if best is not None else None
    figures = _figures(study, spec, out / FIGURES)
    blocks = [("h1", f"Tuning report: {spec.title}"), ("p", _protocol(spec, meta, study, url)),
              ("p", _best_line(spec, best)), ("h2", "Trials"), ("table", [header, *_display(rows)]), ("h2", "Figures"),
              *(("figure", path, caption) for path, caption in figures)]
    return {**reports.write(out, f"lunar-dqn tuning report: {spec.name}", blocks), "trials_csv": out / TRIALS_CSV,
            "best": best_path, "figures": [path for path, _ in figures]}


def _protocol(spec: TuneSpec, meta: dict[str, Any], study: Any, url: str) -> str:
    states: dict[str, int] = {}
    for t in study.get_trials(deepcopy=False):
        states[t.state.name.lower()] = states.get(t.state.name.lower(), 0) + 1
    counts = ", ".join(f"{n} {s}" for s, n in states.items()) or "none yet"
    objectives = " and ".join(f"{o} ({'max' if d == 'maximize' else 'min'}imised)"
                              for o, d in zip(spec.objectives, spec.directions, strict=True))
    searched = ", ".join(spec.keys)
    sets = meta.get("set") or {}
    base = spec.preset if spec.preset is not None else str(spec.config_file)
    return (f"Study {spec.name}: {objectives}, each the {spec.aggregate.upper()} over {meta['seeds']} seed(s) "
            f"per trial; searching "
            f"{searched} on base {base}" + (f" with overrides {format_value(spec.overrides)}" if spec.overrides else "")
            + (f" and --set {format_value(sets)}" if sets else "")
            + f". Sampler {spec.sampler['name']}, pruner {spec.pruner['name']}. Trials: {counts}. Storage: {url}.")


def _figures(study: Any, spec: TuneSpec, folder: Path) -> list[tuple[Path, str]]:
    """Optuna's matplotlib figures; one that cannot be drawn yet (too few trials) is left out."""
    import matplotlib
    import numpy as np

    plt = pyplot()  # the Agg backend before optuna's module imports pyplot
    from optuna.visualization import matplotlib as ovm

    out: list[tuple[Path, str]] = []

    def save(name: str, caption: str, draw: Callable[[], Any], size: tuple[float, float] = (7, 4.5),
             tidy: Callable[[Any], None] | None = None) -> None:
        try:
            with warnings.catch_warnings(), matplotlib.rc_context():  # optuna sets a global style
                warnings.simplefilter("ignore")
                axes = draw()
                fig = np.ravel(axes)[0].figure
                fig.set_size_inches(*size)
                fig.tight_layout()
                if tidy is not None:
                    tidy(axes)
        except (ValueError, RuntimeError, ZeroDivisionError, IndexError):
            plt.close("all")
            return
        save_figure(fig, folder / f"{name}.png", dpi=100)
        out.append((folder / f"{name}.png", caption))

    from optuna.trial import TrialState

    complete = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
    if not complete:
        return out
    few = (f" (from {complete} complete trials only: too few to rank the parameters)"
           if complete < IMPORTANCE_MIN_TRIALS else "")
    multi = len(spec.objectives) > 1
    for i, objective in enumerate(spec.objectives):
        kw = {"target": (lambda t, i=i: t.values[i]) if multi else None, "target_name": objective}
        suffix = f"-{objective}" if multi else ""
        save(f"history{suffix}", f"Optimisation history: {objective} per trial and the best so far",
             lambda kw=kw: ovm.plot_optimization_history(study, **kw))
        if len(spec.keys) >= 1:
            save(f"importances{suffix}", f"Parameter importances for {objective} (PED-ANOVA){few}",
                 lambda kw=kw: ovm.plot_param_importances(study, **kw))
            save(f"slice{suffix}", f"Slices: {objective} against each searched value",
                 lambda kw=kw: ovm.plot_slice(study, **kw), (max(4.0 * len(spec.keys), 5.0), 4.0), tidy_slice)
    if multi:
        save("pareto", "Pareto front of the two objectives",
             lambda: ovm.plot_pareto_front(study, target_names=list(spec.objectives)))
    if any(t.intermediate_values for t in study.get_trials(deepcopy=False)):
        save("intermediate", "Evaluation means reported to the pruner, per trial",
             lambda: ovm.plot_intermediate_values(study))
    return out


def tidy_slice(axes: Any) -> None:
    """Optuna's slice plot made readable: its colour bar moved from over the last panel to a strip
    of its own at the right, and a log axis (a learning rate) ticked at 1, 2 and 5 × 10ⁿ with
    short labels (``2e-4``) and no minor labels, so the labels do not overlap."""
    import numpy as np
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    panels = list(np.ravel(axes))
    fig = panels[0].figure
    for ax in list(fig.axes):
        if ax not in panels:
            ax.remove()  # optuna's colour bar, which tight_layout laid over the last panel
    for ax in panels:
        if ax.get_xscale() == "log":
            ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: format_value(float(x))))
            ax.xaxis.set_minor_formatter(NullFormatter())
    fig.tight_layout(rect=(0, 0, 0.93, 1))
    coloured = [c for ax in panels for c in ax.collections if c.get_array() is not None]
    if coloured:
        right = max(ax.get_position().x1 for ax in panels)
        fig.colorbar(coloured[-1], cax=fig.add_axes((right + 0.015, 0.2, 0.012, 0.6)), label="Trial")


def _display(rows: list[list[Any]]) -> list[list[str]]:
    """The trial table's cells as text."""
    return [[format_value(c) if isinstance(c, list | tuple) else _num(c) for c in row] for row in rows]


def _best_line(spec: TuneSpec, best: Any) -> str:
    if best is None:
        return "No trial has completed yet."
    values = ", ".join(f"{o} **{_num(v)}**" for o, v in zip(spec.objectives, best.values, strict=True))
    params = ", ".join(f"{k} = {format_value(v)}" for k, v in spec.decode(best.params).items())
    return (f"Best trial {best.number}: {values}; {params}. Its config: `best.yaml` "
            "(`lunar-dqn train --config best.yaml`).")

