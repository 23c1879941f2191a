"""Run a study: ask Optuna for a batch of trials, train them as populations, tell the values.

Each batch asks for ``population_size × workers`` trials (fewer near the end), groups them by
shape into populations of at most ``population_size`` trials, each trial with its S seeds side by
side (S agents), and trains the populations as jobs of :mod:`lunar_dqn.jobs`. A trial's value is
each objective over its seeds, by the spec's ``aggregate`` (IQM or mean, :mod:`lunar_dqn.apps.tune.spec`).

Pruning: after each periodic evaluation the trainer's ``on_evaluation`` hook reports the aggregate of a
trial's evaluation means to its Optuna trial (step: env steps) and asks the pruner; a pruned
trial's agents stop stepping while the rest of the population goes on. Workers reach the trial
through the storage (the study loaded by name, ``optuna.trial.Trial(study, trial_id)``): SQLite
works for local workers and a local Ray; a Ray cluster needs a database every node can reach
(``--storage postgresql://...``).

Kill and rerun: told trials are kept; a trial left RUNNING by a killed (or Ctrl-C'd) run is marked
FAIL (user attribute ``interrupted``) and enqueued again once with the same parameters (``retry_of``
names it); a retry left RUNNING is not retried again. Interrupted trials never count towards
``--trials``; so no trial is counted twice. The retries are asked first and grouped as their
populations were, so each population resumes from its last checkpoint in DIR/tmp/ (the same
trials and seeds give the same job) instead of training from zero.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from lunar_dqn import jobs
from lunar_dqn.apps.specfile import DEFAULT_POPULATION, what_changed
from lunar_dqn.apps.tune.spec import (
    CLOCK_NEVER_US,
    NEVER_SOLVED_FACTOR,
    TuneSpec,
    TuneSpecError,
    combine,
    load_tune_spec,
)
from lunar_dqn.apps.tune.storage import (
    DATABASE,
    META,
    TMP,
    default_storage,
    import_optuna,
    open_storage,
    read_meta,
    spec_of,
)
from lunar_dqn.config import Config
from lunar_dqn.core.stats import iqm
from lunar_dqn.errors import ConfigError, LunarDQNError, RunDirError
from lunar_dqn.io import rundir
from lunar_dqn.training.progress import Progress


@dataclass
class StudySummary:
    """What :func:`run_study` did."""

    out: Path
    study_name: str
    storage: str
    trials: int                                          # the study's trials that count (see counted)
    told: list[int] = field(default_factory=list)        # trial numbers finished by this call
    retried: list[int] = field(default_factory=list)     # numbers of interrupted trials enqueued again
    best: dict[str, Any] | None = None                   # {"number", "values", "params"} (first of a front)
    interrupted: bool = False
    wall_s: float = 0.0


def make_sampler(settings: dict[str, Any]) -> Any:
    samplers = import_optuna().samplers
    return _construct({"tpe": samplers.TPESampler, "random": samplers.RandomSampler,
                       "nsgaii": samplers.NSGAIISampler}, settings, "sampler")


def make_pruner(settings: dict[str, Any]) -> Any:
    pruners = import_optuna().pruners
    return _construct({"none": pruners.NopPruner, "median": pruners.MedianPruner,
                       "percentile": pruners.PercentilePruner, "successive_halving": pruners.SuccessiveHalvingPruner,
                       "hyperband": pruners.HyperbandPruner, "threshold": pruners.ThresholdPruner}, settings, "pruner")


def _construct(classes: dict[str, Any], settings: dict[str, Any], what: str) -> Any:
    """``classes[settings["name"]]`` built with the other settings as keyword arguments."""
    import warnings

    cls = classes[settings["name"]]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # ExperimentalWarning and the like
            return cls(**{k: v for k, v in settings.items() if k != "name"})
    except (TypeError, ValueError) as exc:
        raise TuneSpecError(f"{what} {settings['name']}: {str(exc).splitlines()[0]}; see Optuna's documentation "
                            f"of {cls.__name__} for its keyword arguments") from None


def seed_value(seed: dict[str, Any], objective: str, solved_at: float, population_wall_s: float,
               clock_limit_s: float | None = None) -> float | None:
    """One seed's objective from its periodic evaluations ``[[env_steps, mean, wall_s], ...]``
    (None: no evaluation to measure it on); a clock_to_solve over ``clock_limit_s`` seconds counts
    as never solved. A seed of a trial with ``stop_when_solved`` carries ``solved_step`` (the env
    step its solve was confirmed at, None: never): it solved there, not at an earlier evaluation
    >= ``solved_at`` whose confirmation failed."""
    evals = seed["evaluations"]
    if objective == "final_eval":
        return float(evals[-1][1]) if evals else None
    first = next((e for e in evals if e[1] >= solved_at), None)
    if "solved_step" in seed:  # stop_when_solved: the evaluation whose confirmation agreed, not the first >= 200
        first = next((e for e in evals if e[0] == seed["solved_step"]), None)
    if objective == "steps_to_solve":
        return float(first[0]) if first is not None else NEVER_SOLVED_FACTOR * float(seed["budget"])
    if objective == "seconds_to_solve":
        return float(first[2]) if first is not None else NEVER_SOLVED_FACTOR * float(population_wall_s)
    if objective == "clock_to_solve":  # env steps to solve x one agent's µs per env step
        clock = None if first is None else float(first[0]) * float(seed["us_per_step"]) / 1e6
        if clock is None or (clock_limit_s is not None and clock > clock_limit_s):
            return NEVER_SOLVED_FACTOR * float(seed["budget"]) * CLOCK_NEVER_US / 1e6
        return clock
    raise AssertionError(objective)


def trial_values(result: dict[str, Any], spec: TuneSpec, population_wall_s: float) -> tuple[list[float] | None,
                                                                                             dict[str, list]]:
    """(each objective over the seeds, by the spec's aggregate, or None if a seed could not be
    measured; per-seed values)."""
    per_seed = {o: [seed_value(s, o, spec.solved_at, population_wall_s, spec.clock_limit_s) for s in result["seeds"]]
                for o in spec.objectives}
    if any(v is None for values in per_seed.values() for v in values):
        return None, per_seed
    return [spec.combine(per_seed[o]) for o in spec.objectives], per_seed


def train_trials(job: jobs.Job, progress: Callable[[Progress], None] | None = None) -> dict[str, Any]:
    """Train (or resume) the trials of one population (S agents per trial, their configs trial by
    trial) and return their evaluations (a :mod:`lunar_dqn.jobs` work function). ``job.payload``:
    ``{"trials": [{"id", "number", "seeds": S}], "storage", "study", "pruner": {...}, "objectives":
    [...], "solved_at"}``. Returns ``{"job", "interrupted", "wall_s", "trials": [{"id", "number",
    "pruned_at", "seeds": [{"seed", "evaluations": [[env_steps, mean, wall_s], ...], "test_mean",
    "diverged", "env_steps", "budget", "resumed_from"}]}]}`` (``resumed_from``: the env steps of
    the checkpoint the seed went on from, 0 if it trained from the start)."""
    task = job.payload
    configs = [Config.from_dict(c) for c in job.configs]
    owner = [i for i, t in enumerate(task["trials"]) for _ in range(t["seeds"])]  # agent -> trial index
    handles = _trial_handles(task) if task["pruner"]["name"] != "none" else []
    # a *_to_solve objective stops a seed at its solve; with stop_when_solved the trainer does, once confirmed
    confirming = configs[0].stop_when_solved
    stop_on_solve = all(o.endswith("_to_solve") for o in task["objectives"]) and not confirming
    costs = _calibrate(task, configs, owner) if "clock_to_solve" in task["objectives"] else []
    limit = task.get("clock_limit_s")
    pruned_at: dict[int, int] = {}  # trial index -> the env step it was pruned at

    def on_evaluation(agents: np.ndarray, env_steps: np.ndarray, means: np.ndarray) -> list[int]:
        """The agents to stop: solved, past the clock limit, or of a trial the pruner prunes."""
        seen = [(int(k), int(s), float(m)) for k, s, m in zip(agents, env_steps, means, strict=True)]
        stop = [k for k, s, m in seen if (stop_on_solve and m >= task["solved_at"])
                or (limit is not None and s * costs[owner[k]] / 1e6 >= limit)]
        return stop + _pruned(handles, owner, task["aggregate"], seen, pruned_at)

    with jobs.train_job(job, progress, on_evaluation) as done:
        result = done.result
        logged = rundir.read_evaluations(done.run_dir)
        entries = rundir.read_test(done.run_dir)["agents"] if confirming and not result.interrupted else []
    trials = []
    for i, t in enumerate(task["trials"]):
        seeds = [_seed_result(k, configs[k], result, logged.get(k), entries[k] if entries else None,
                              costs[i] if costs else None) for k in range(len(owner)) if owner[k] == i]
        trials.append({"id": t["id"], "number": t["number"], "pruned_at": pruned_at.get(i), "seeds": seeds})
    return {"job": job.index, "interrupted": result.interrupted, "wall_s": result.wall_s, "trials": trials}


def _trial_handles(task: dict[str, Any]) -> list[Any]:
    """The Optuna trials of a :func:`train_trials` payload, loaded through the storage (to report to)."""
    optuna = import_optuna()
    study = optuna.load_study(study_name=task["study"], storage=open_storage(task["storage"]),
                              pruner=make_pruner(task["pruner"]))
    return [optuna.trial.Trial(study, t["id"]) for t in task["trials"]]


def _pruned(handles: list[Any], owner: list[int], aggregate: str, seen: list[tuple[int, int, float]],
            pruned_at: dict[int, int]) -> list[int]:
    """Report each trial's ``aggregate`` of its agents' means in ``seen`` (agent, env steps, mean) to
    its Optuna trial in ``handles`` (none: no pruner); return the agents of the trials it prunes."""
    if not handles:
        return []
    by_trial: dict[int, list[tuple[int, float]]] = {}
    for k, s, m in seen:
        by_trial.setdefault(owner[k], []).append((s, m))
    stop = []
    for i, items in by_trial.items():
        step = max(s for s, _ in items)
        handles[i].report(combine(aggregate, [m for _, m in items]), step)
        if handles[i].should_prune():
            pruned_at[i] = step
            stop.extend(k for k in range(len(owner)) if owner[k] == i)
    return stop


def _seed_result(k: int, config: Config, result: Any, logged: dict[str, np.ndarray] | None,
                 entry: dict[str, Any] | None, us_per_step: float | None) -> dict[str, Any]:
    """Agent ``k``'s seed in :func:`train_trials`' result (``result``: the population's TrainResult;
    ``logged``: its evaluations.csv columns; ``entry``: its test.json entry, with stop_when_solved)."""
    evaluations = []
    if logged is not None:
        evaluations = [[int(s), float(m), float(w)]
                       for s, m, w in zip(logged["env_steps"], logged["mean_reward"], logged["wall_s"], strict=True)]
    test = result.tests[k]
    seed = {"seed": config.seed, "evaluations": evaluations, "test_mean": None if test is None else float(test["mean"]),
            "diverged": bool(result.diverged[k]), "env_steps": int(result.env_steps[k]),
            "budget": config.budget[1], "resumed_from": int(result.resumed_from[k])}
    if entry is not None:
        seed["solved_step"] = int(entry["tested_env_step"]) if entry.get("stop_reason") == "solved" else None
    if us_per_step is not None:
        seed["us_per_step"] = us_per_step
    return seed


def _calibrate(task: dict[str, Any], configs: list[Config], owner: list[int]) -> list[float]:
    """clock_to_solve's cost per trial of a population job: µs per env step of its config alone,
    stepped as the population will step it (compiled or eager), measured before the population
    trains so that ``clock_limit_s`` can stop a seed on the clock."""
    from lunar_dqn.apps.tune.clock import us_per_env_step
    from lunar_dqn.core.devices import resolve_device
    from lunar_dqn.training.compiling import resolve_compile
    from lunar_dqn.training.population import compile_spec

    device, _ = resolve_device(configs[0].device, configs[0].hidden_sizes, len(configs))
    compiled, _ = resolve_compile(compile_spec(configs), device)
    return [us_per_env_step(configs[owner.index(i)].replace(compile="on" if compiled else "off"))
            for i in range(len(task["trials"]))]


def counted(study: Any) -> int:
    """Trials that count towards ``--trials``: finished ones, less those interrupted by a kill."""
    from optuna.trial import TrialState

    return sum(1 for t in study.get_trials(deepcopy=False)
               if t.state in (TrialState.COMPLETE, TrialState.PRUNED)
               or (t.state == TrialState.FAIL and not t.user_attrs.get("interrupted")))


def recover(study: Any, space: list[str] | None = None) -> list[int]:
    """Mark the trials a killed run left RUNNING as FAIL (``interrupted``) and enqueue each again,
    once, with the same parameters; return the numbers enqueued again. A trial killed while it was
    being asked (some of ``space``'s parameters not yet drawn) never trained: it is not retried."""
    from optuna.trial import TrialState

    retried = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study._storage.set_trial_user_attr(t._trial_id, "interrupted", True)
        study.tell(t.number, state=TrialState.FAIL)
        if t.user_attrs.get("retry_of") is None and set(space or t.params) <= set(t.params):
            study.enqueue_trial(dict(t.params), user_attrs={"retry_of": t.number})
            retried.append(t.number)
    return retried


def _portable(spec: TuneSpec) -> dict[str, Any]:
    """The spec's mapping with its config file as an absolute path (readable from anywhere)."""
    raw = dict(spec.raw)
    if spec.config_file is not None:
        raw["config"] = str(spec.config_file.resolve())
    return json.loads(json.dumps(raw, default=str))


def _identity(spec: TuneSpec, seeds: int, overrides: dict[str, Any]) -> dict[str, Any]:
    """What a rerun must repeat to continue the same study (--trials may change)."""
    raw = {k: v for k, v in _portable(spec).items() if k != "trials"}
    return json.loads(json.dumps({"spec": raw, "seeds": seeds, "set": overrides}, default=str))


@dataclass(frozen=True)
class Asked:
    """A trial asked of Optuna, with the config its values give (seed: its first seed's)."""

    trial: Any  # an optuna.trial.Trial
    config: Config


def run_study(spec: TuneSpec | str | Path, out: str | Path, *, trials: int | None = None,
              population_size: int = DEFAULT_POPULATION, workers: int = 1, backend: str = "local",
              seeds: int | None = None, overrides: dict[str, Any] | None = None, storage: str | None = None,
              address: str | None = None, progress: Callable[[dict[str, Any]], None] | None = None
              ) -> StudySummary:
    """Run (or continue) the study of ``spec`` (a :class:`TuneSpec` or a spec file) in the tuning
    directory ``out`` (created; a rerun continues it) until ``trials`` trials count (default: the
    spec's); resumable, one runner per ``out``. ``population_size``: the most trials trained together
    as one population (each with S seeds); ``workers``: populations trained at once, as local
    processes (1: in this process) or Ray tasks on ``backend`` ``ray`` (the cluster at ``address``,
    default a local Ray); each batch asks for ``population_size × workers`` trials. ``seeds``: per
    trial instead of the spec's; ``overrides``: config values for every trial (``--set``; not a key
    of the space); ``storage``: a SQLAlchemy URL (default ``sqlite:///DIR/study.db``). ``progress``
    is called with ``{"done", "total", "best"}`` about twice a second while populations train and
    after each told trial: ``done`` counts trials (fractional while they train), ``best`` is the best
    value so far (None before one, and with two objectives). Bad input raises
    :class:`~lunar_dqn.errors.LunarDQNError` before anything is written."""
    if not isinstance(spec, TuneSpec):
        spec = load_tune_spec(spec)
    overrides = dict(overrides or {})
    seeds = spec.seeds if seeds is None else seeds
    total = spec.trials if trials is None else trials
    for name, value in (("--trials", total), ("--population-size", population_size)):
        if value < 1:
            raise TuneSpecError(f"{name} {value} is invalid: expected at least 1")
    where = jobs.make_backend(backend, workers, address)
    spec.check(overrides, seeds)
    sampler, pruner = make_sampler(spec.sampler), make_pruner(spec.pruner)
    out = Path(out)
    identity = _identity(spec, seeds, overrides)
    storage = _check_out(out, identity, storage)
    url = storage or default_storage(out)
    if storage is not None:
        open_storage(url)  # a bad URL fails before DIR is made
    began = time.monotonic()
    fresh, existed = not (out / META).exists(), out.exists()
    with rundir.locked(out):
        if not (out / META).exists():
            _write_meta(out, {"study": spec.name, "storage": storage, "seeds": seeds, "set": overrides,
                              "spec": _portable(spec)})
        study = _open_study(spec, url, identity, sampler, pruner)
        summary = StudySummary(out, spec.name, url, 0, retried=recover(study, spec.keys))
        _enqueue(study, spec)
        left = total - counted(study)
        if progress is not None and left > 0:  # what is coming, before it starts (issue 46)
            progress({"done": total - left, "total": total, "best": _best_value(study),
                      "note": estimate_note(spec, overrides, left, seeds, population_size, where.workers)})
        try:
            _loop(study, spec, out, url, total, population_size, workers, where, seeds, overrides,
                  progress, summary)
        except KeyboardInterrupt:
            summary.interrupted = True
        except LunarDQNError:
            if fresh and not _trained_any(study):  # a failed start (Ray unreachable, ...): nothing to resume
                rundir.remove_unstarted(out, [META, DATABASE] if storage is None else [META], [TMP], existed)
            raise
        summary.trials = counted(study)
        summary.best = _keep_best(study, spec, out, overrides)
    summary.wall_s = time.monotonic() - began
    return summary


def _check_out(out: Path, identity: dict[str, Any], storage: str | None) -> str | None:
    """Check that ``out`` is new, empty or holds this study (its meta file records ``identity``);
    return the storage URL to use: ``storage``, else the meta file's (None: the default in ``out``)."""
    if (out / META).exists():
        meta = read_meta(out)
        recorded = _identity(spec_of(meta), int(meta["seeds"]), dict(meta.get("set") or {}))
        if recorded != identity:
            raise RunDirError(f"{out} holds a study made with another spec, --seeds or --set "
                              f"({what_changed(recorded, identity)}); use a new --out, "
                              "or rerun with the same spec and options")
        return storage or meta.get("storage")
    if out.exists() and (not out.is_dir() or any(p.name != rundir.LOCK for p in out.iterdir())):
        raise RunDirError(f"{out} holds other files; give a new or empty --out")
    return storage


def _write_meta(out: Path, meta: dict[str, Any]) -> None:
    """Write the tuning directory's meta file (YAML, atomically): what a rerun must repeat."""
    rundir.write_atomic(out / META, yaml.safe_dump(json.loads(json.dumps(meta, default=str)), sort_keys=False).encode())


def _open_study(spec: TuneSpec, url: str, identity: dict[str, Any], sampler: Any, pruner: Any) -> Any:
    """The Optuna study of ``spec`` in the storage at ``url``, created (recording ``identity`` and
    the objectives) or loaded; a study of that name made with another spec is refused."""
    optuna = import_optuna()
    study = optuna.create_study(storage=open_storage(url), study_name=spec.name, directions=spec.directions,
                                sampler=sampler, pruner=pruner, load_if_exists=True)
    if study.user_attrs.get("lunar_dqn") is None:
        study.set_user_attr("lunar_dqn", identity)
        study.set_user_attr("objectives", list(spec.objectives))
    elif study.user_attrs["lunar_dqn"] != identity:
        raise RunDirError(f"the storage {url} already holds a study {spec.name!r} made with another spec; "
                          "use another --storage or rename the spec (name: ...)")
    return study


def _enqueue(study: Any, spec: TuneSpec) -> None:
    """Enqueue the spec's ``enqueue`` trials (values encoded as the space's) in a study that has no trial yet."""
    if study.get_trials(deepcopy=False):
        return
    by_name = {p.name: p for p in spec.space}
    for item in spec.enqueue:
        study.enqueue_trial({k: by_name[k].encode_value(v) for k, v in item.items()})


def _keep_best(study: Any, spec: TuneSpec, out: Path, overrides: dict[str, Any]) -> dict[str, Any] | None:
    """The study's best trial as ``{"number", "values", "params"}`` (None: none yet), written to ``out``."""
    from lunar_dqn.apps.tune.reporting import best_trial, write_best

    best = best_trial(study)
    if best is None:
        return None
    write_best(out, spec, overrides, best)
    return {"number": best.number, "values": list(best.values), "params": spec.decode(best.params)}


def estimate_note(spec: TuneSpec, overrides: dict[str, Any], trials: int, seeds: int, population_size: int,
                  workers: int) -> str:
    """``trials`` trials of ``seeds`` seeds each, in populations of ``population_size`` trials, in
    words with a rough time (the spec's base config at every trial: the searched values change
    the rate; :mod:`lunar_dqn.apps.experiments.estimate`)."""
    from lunar_dqn.apps.experiments import estimate

    try:
        base = spec.config({}, overrides)
    except ConfigError:  # the base alone is no valid config: only the count
        return f"{trials} trials to train, {seeds} seed{'s' if seeds != 1 else ''} each"
    sizes = [min(population_size, trials - i) for i in range(0, trials, population_size)]
    populations = [[base] * (n * seeds) for n in sizes]
    seconds = estimate.plan_seconds(populations, workers)
    return (f"{trials} trials to train, {seeds} seed{'s' if seeds != 1 else ''} each, in {len(sizes)} "
            f"population{'s' if len(sizes) != 1 else ''}; estimate: {estimate.describe(seconds)} of training on "
            f"{workers} worker{'s' if workers != 1 else ''} at the spec's base values, from the {estimate.SOURCE}; "
            "a slower machine, or larger searched values, take longer")


def _trained_any(study: Any) -> bool:
    """Whether any trial of ``study`` trained to an end (complete, pruned or failed)."""
    from optuna.trial import TrialState

    return bool(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL)))


def _loop(study: Any, spec: TuneSpec, out: Path, url: str, total: int, population_size: int, workers: int,
          where: jobs.Backend, seeds: int, overrides: dict[str, Any],
          progress: Callable[[dict[str, Any]], None] | None, summary: StudySummary) -> None:
    """Ask, train and tell batches of ``population_size × workers`` trials (the retries first, in
    the populations they trained in) until ``total`` trials count, or a signal stops a batch."""
    shown = _StudyProgress(study, total, progress) if progress is not None else None
    folder = out / TMP if where.shares_disk else None
    common = {"storage": url, "study": spec.name, "pruner": spec.pruner, "objectives": list(spec.objectives),
              "solved_at": spec.solved_at, "aggregate": spec.aggregate, "clock_limit_s": spec.clock_limit_s}
    asked: dict[int, Any] = {}  # trial number -> Optuna trial, of the batch in training

    def file(job: jobs.Job, result: dict[str, Any]) -> None:
        if result["interrupted"]:  # its trials are retried when the study goes on
            return
        for t in result["trials"]:
            _tell(study, spec, asked[t["number"]], t, result["wall_s"])
            summary.told.append(t["number"])
        if shown is not None:
            shown.told(job.index)

    batch = 0
    retries = len(summary.retried)  # asked first (they were enqueued), grouped as they trained before
    while (done := counted(study)) < total:
        runs = _ask(study, spec, overrides, retries or min(total - done, population_size * workers), summary.told)
        asked = {run.trial.number: run.trial for run in runs}
        populations = (_retry_groups(study, runs) if retries
                       else jobs.group_by_shape(runs, lambda r: r.config, population_size, workers))
        retries = 0
        todo = _batch_jobs(populations, seeds, batch, folder, common)
        if shown is not None:
            shown.new_batch({job.index: len(job.payload["trials"]) for job in todo})
        summary.interrupted = jobs.submit(todo, train_trials, where, out / TMP, file,
                                          None if shown is None else shown.training)
        if summary.interrupted:
            return
        batch += 1


class _StudyProgress(jobs.BatchTally):
    """The trials done (fractional while populations train), told to :func:`run_study`'s
    ``progress`` as ``{"done", "total", "best"}`` after every change (``note``: a compile's wait)."""

    def __init__(self, study: Any, total: int, progress: Callable[[dict[str, Any]], None]):
        self.study, self.total, self.progress = study, total, progress
        self.best = _best_value(study)

        def show(done: float, _env_steps: int, _testing: int) -> None:
            progress({"done": min(done, total), "total": total, "best": self.best})

        super().__init__(show, counted(study))

    def training(self, job: int, p: Progress) -> None:
        """A job's record; a phase-"compile" one is a wait before the first step, said by its note."""
        if p.phase != "compile":
            super().training(job, p)
        elif p.note:
            self.progress({"done": self.done, "total": self.total, "best": self.best, "note": p.note})

    def told(self, job: int) -> None:
        """Job ``job``'s trials were told: the best value and the trials that count, read again."""
        self.best = _best_value(self.study)
        self.finished(job, 0, done=counted(self.study))


def _ask(study: Any, spec: TuneSpec, overrides: dict[str, Any], count: int, told: list[int]) -> list[Asked]:
    """Ask Optuna for ``count`` trials, each with its config; a trial whose values no config allows
    is told FAIL at once (its ``error`` user attribute says why; its number added to ``told``)."""
    from optuna.trial import TrialState

    distributions = {p.name: p.distribution() for p in spec.space}
    runs = []
    for trial in [study.ask(distributions) for _ in range(count)]:
        try:
            config = spec.config(spec.decode(trial.params), overrides)
        except ConfigError as exc:  # a combination of values no config allows
            trial.set_user_attr("error", str(exc))
            study.tell(trial, state=TrialState.FAIL)
            told.append(trial.number)
            continue
        runs.append(Asked(trial, config))
    return runs


def _batch_jobs(populations: list[list[Asked]], seeds: int, batch: int, folder: Path | None,
                common: dict[str, Any]) -> list[jobs.Job]:
    """One job per population of batch ``batch``: its trials' configs, ``seeds`` each (seed, seed + 1,
    ...), ``common`` in its payload; a trial's ``population`` attribute lets a retry regroup them."""
    todo = []
    for i, population in enumerate(populations):
        configs = [run.config.replace(seed=run.config.seed + s).to_dict() for run in population for s in range(seeds)]
        trials = [{"id": run.trial._trial_id, "number": run.trial.number, "seeds": seeds} for run in population]
        for run in population:
            run.trial.set_user_attr("population", f"{batch}-{i}")
        todo.append(jobs.resumable_job(i, configs, folder, {"trials": trials, **common}))
    return todo


def _retry_groups(study: Any, runs: list[Asked]) -> list[list[Asked]]:
    """The retried trials' runs grouped by the population their first attempt trained in (its
    ``population`` user attribute), in the order they were: so each job is the one a kill left."""
    attempts = {t.number: t for t in study.get_trials(deepcopy=False)}
    groups: dict[str, list[Asked]] = {}
    for run in runs:
        retry = attempts[run.trial.number].user_attrs.get("retry_of")
        first = attempts.get(retry) if retry is not None else None
        label = first.user_attrs.get("population", run.trial.number) if first is not None else run.trial.number
        groups.setdefault(str(label), []).append(run)
    return list(groups.values())


def _best_value(study: Any) -> float | None:
    from lunar_dqn.apps.tune.reporting import best_trial

    best = best_trial(study) if len(study.directions) == 1 else None
    return None if best is None else float(best.value)


def _tell(study: Any, spec: TuneSpec, trial: Any, result: dict[str, Any], population_wall_s: float) -> None:
    from optuna.trial import TrialState

    values, per_seed = trial_values(result, spec, population_wall_s)
    tests = [s["test_mean"] for s in result["seeds"] if s["test_mean"] is not None]
    trial.set_user_attr("seed_values", per_seed)
    trial.set_user_attr("seeds", [s["seed"] for s in result["seeds"]])
    trial.set_user_attr("env_steps", sum(s["env_steps"] for s in result["seeds"]))
    trial.set_user_attr("diverged", sum(s["diverged"] for s in result["seeds"]))
    if "us_per_step" in result["seeds"][0]:  # clock_to_solve's calibration
        trial.set_user_attr("us_per_step", result["seeds"][0]["us_per_step"])
    if any(s["resumed_from"] for s in result["seeds"]):  # a retry that went on from a kill's checkpoint
        trial.set_user_attr("resumed_from", [s["resumed_from"] for s in result["seeds"]])
    # a seed stopped at its solve (a *_to_solve objective) or diverged is not tested: test_iqm is over the others
    trial.set_user_attr("tested_seeds", len(tests))
    if tests:
        trial.set_user_attr("test_iqm", iqm(tests))
    if result["pruned_at"] is not None:
        trial.set_user_attr("pruned_at", result["pruned_at"])
        study.tell(trial, state=TrialState.PRUNED)
    elif values is None:
        trial.set_user_attr("error", "a seed had no periodic evaluation (diverged before the first?)")
        study.tell(trial, state=TrialState.FAIL)
    else:
        study.tell(trial, values)

