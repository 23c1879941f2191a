"""Jobs: one population to train each, the grouping that makes them, and the work that trains one.

A :class:`Job` is plain data (it crosses processes); a job named by its configs
(:func:`resumable_job`) lives in a folder that the next attempt at the same configs resumes.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from lunar_dqn.config import SHARED_FIELDS, Config
from lunar_dqn.errors import ConfigError
from lunar_dqn.io import rundir
from lunar_dqn.training.progress import Progress

if TYPE_CHECKING:  # the trainer (torch) loads only when a job trains: `--help` stays fast
    from lunar_dqn.training.scoring import EvaluationFn
    from lunar_dqn.training.trainer import TrainResult

T = TypeVar("T")


def even_split(items: int, parts: int) -> list[tuple[int, int]]:
    """Contiguous ``(start, stop)`` shares of ``items`` over ``parts``, sizes differing by at most
    one, the larger first: ``even_split(5, 2) == [(0, 3), (3, 5)]``."""
    size, extra = divmod(items, parts)
    out, start = [], 0
    for i in range(parts):
        stop = start + size + (1 if i < extra else 0)
        out.append((start, stop))
        start = stop
    return out


def shape_key(config: Config) -> str:
    """Configs with the same key may train in one population (:data:`SHARED_FIELDS`, the budget's kind)."""
    shared = {name: getattr(config, name) for name in SHARED_FIELDS}
    shared["budget"] = config.budget[0]
    return json.dumps(shared, sort_keys=True, default=list)


def group_by_shape(items: Sequence[T], config_of: Callable[[T], Config], max_size: int,
                   min_groups: int = 1) -> list[list[T]]:
    """Groups of ``items`` sharing :func:`shape_key`, at most ``max_size`` each, split evenly, and
    split further (while a group has more than one item) until there are ``min_groups``, so that
    every worker has something to do."""
    if max_size < 1:
        raise ConfigError(f"--population-size {max_size} is invalid: expected at least 1")
    by_shape: dict[str, list[T]] = {}
    for item in items:
        by_shape.setdefault(shape_key(config_of(item)), []).append(item)
    counts = {key: math.ceil(len(group) / max_size) for key, group in by_shape.items()}
    while sum(counts.values()) < min_groups:
        splittable = [k for k in counts if counts[k] < len(by_shape[k])]
        if not splittable:
            break
        widest = max(splittable, key=lambda k: len(by_shape[k]) / counts[k])
        counts[widest] += 1
    return [group[a:b] for key, group in by_shape.items() for a, b in even_split(len(group), counts[key])]


@dataclass
class Job:
    """One population to train."""

    index: int                     # its place in the batch submitted (progress and results name it)
    configs: list[dict[str, Any]]  # one Config.to_dict() per agent (plain data: it crosses processes)
    run_dir: str | None = None     # resumed from its checkpoint by the next attempt; None: a temporary one
    payload: dict[str, Any] = field(default_factory=dict)  # what work needs besides (run ids, a pruner, ...)


def job_key(configs: Sequence[dict[str, Any]]) -> str:
    """A name for a job's run directory that only the same configs (seeds included) give."""
    text = json.dumps(list(configs), sort_keys=True, default=str)
    return "job-" + hashlib.sha1(text.encode()).hexdigest()[:12]


def resumable_job(index: int, configs: list[dict[str, Any]], folder: Path | None,
                  payload: dict[str, Any]) -> Job:
    """A job whose run directory is ``folder/<job_key>``, so that the next attempt at the same
    configs resumes it (None: a temporary run directory, e.g. on Ray)."""
    return Job(index, configs, None if folder is None else str(folder / job_key(configs)), payload)


def discard(job: Job) -> None:
    """Remove a job's own run directory once its results are kept elsewhere."""
    if job.run_dir is not None:
        shutil.rmtree(job.run_dir, ignore_errors=True)


@dataclass
class JobRun:
    """A job's training as it ended: the result and the run directory holding its files."""

    result: TrainResult  # its resumed_from: each agent's env steps where this attempt began
    run_dir: Path


@contextlib.contextmanager
def train_job(job: Job, progress: Callable[[Progress], None] | None = None,
              on_evaluation: EvaluationFn | None = None) -> Iterator[JobRun]:
    """Train the job's population in its run directory, or resume it from its checkpoint there, or
    take the finished run a killed attempt left; yields the :class:`JobRun` while its files exist
    (a temporary directory goes after the ``with``; the caller removes a job's own run directory
    once it has filed the results)."""
    from lunar_dqn.training.trainer import Trainer, result_from_test

    configs = [Config.from_dict(c) for c in job.configs]
    temporary = job.run_dir is None
    run = Path(tempfile.mkdtemp(prefix="lunar-dqn-job.")) / "run" if temporary else Path(job.run_dir)
    try:
        if (run / rundir.TEST).is_file():  # trained to the end; the files were not taken yet
            result = result_from_test(run, configs)
            yield JobRun(result, run)
            return
        fresh = not (run / rundir.CHECKPOINT).exists()
        if fresh and run.exists():  # stopped before its first checkpoint: nothing to keep
            shutil.rmtree(run)
        run.parent.mkdir(parents=True, exist_ok=True)
        with rundir.claimed(run, fresh=fresh):
            result = Trainer(configs, run, fresh=fresh, on_evaluation=on_evaluation, progress=progress).run(progress)
        yield JobRun(result, run)
    finally:
        if temporary:
            shutil.rmtree(run.parent, ignore_errors=True)


def remove_stale(folder: Path, keep: Sequence[Job]) -> None:
    """Remove what ``folder`` holds but the run directories of ``keep`` (a kill's leftovers from
    another grouping: a different --population-size or --workers)."""
    wanted = {Path(j.run_dir).name for j in keep if j.run_dir is not None}
    if folder.is_dir():
        for entry in folder.iterdir():
            if entry.name not in wanted:
                shutil.rmtree(entry, ignore_errors=True) if entry.is_dir() else entry.unlink(missing_ok=True)


Work = Callable[[Job, Callable[[Progress], None] | None], dict[str, Any]]  # work(job, progress) -> result
OnProgress = Callable[[int, Progress], None]  # (job index, its latest progress)
