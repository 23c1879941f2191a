"""One way to run many trainings: jobs, the grouping that makes them, the backends that run them.

A :class:`Job` is one population to train (its agents' configs) in a work directory of its own.
The experiment runner and the tuner both turn their runs or trials into jobs (grouped by shape
with :func:`group_by_shape`, split evenly with :func:`even_split`, the split ``train --workers``
uses too) and hand them to :func:`run_jobs` with a *work* function that trains the job
(:func:`train_job`) and turns its run directory into what the caller files. Backends:

* ``local``: with one worker, in this process, one job after another; with more, a pool of
  spawned worker processes, one torch thread each (a worker whose parent died of a SIGKILL
  checkpoints and stops);
* ``ray``: Ray tasks (``num_cpus=1``) on a cluster or a local Ray.

A job's work directory is named by its configs (:func:`job_key`), so a rerun after a kill or a
Ctrl-C finds the same directory and :func:`train_job` resumes the population from its last
checkpoint instead of training it from zero (on Ray, whose nodes need not share a disk, jobs work
in temporary directories and start over).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from lunar_dqn import rundir
from lunar_dqn.config import SHARED_FIELDS, Config
from lunar_dqn.errors import ConfigError, LunarDQNError
from lunar_dqn.progress import Progress
from lunar_dqn.trainer import EvaluationFn, Trainer, TrainResult, result_from_test

BACKENDS = ("local", "ray")
POPULATION = "population"  # the run directory inside a job's work directory

T = TypeVar("T")


# ---------------------------------------------------------------------------------------------
# splitting and grouping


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


# ---------------------------------------------------------------------------------------------
# jobs


@dataclass
class Job:
    """One population to train.

    Attributes:
        index: its place in the batch submitted (progress and results name it).
        configs: one ``Config.to_dict()`` per agent (plain data: it crosses process boundaries).
        workdir: where it trains (``workdir/population`` is its run directory, resumed from its
            checkpoint by the next attempt); None: a temporary directory, removed after.
        payload: what the work function needs besides (run ids, trial ids, a pruner, ...).
    """

    index: int
    configs: list[dict[str, Any]]
    workdir: str | None = None
    payload: dict[str, Any] = field(default_factory=dict)


def job_key(configs: Sequence[dict[str, Any]]) -> str:
    """A name for a job's work directory that only the same configs (seeds included) give."""
    text = json.dumps(list(configs), sort_keys=True, default=str)
    return "job-" + hashlib.sha1(text.encode()).hexdigest()[:12]


@dataclass
class JobRun:
    """A job's training as it ended: the result and the run directory holding its files."""

    result: TrainResult
    run_dir: Path
    resumed_from: list[int]  # each agent's env steps at the checkpoint it resumed from (0: fresh)


@contextlib.contextmanager
def train_job(job: Job, progress: Callable[[Progress], None] | None = None,
              on_evaluation: EvaluationFn | None = None) -> Iterator[JobRun]:
    """Train the job's population in its work directory, or resume it from its checkpoint there, or
    take the finished run a killed attempt left; yields the :class:`JobRun` while its files exist
    (a temporary directory goes after the ``with``; a work directory stays until the caller, who
    filed its results, removes it)."""
    configs = [Config.from_dict(c) for c in job.configs]
    temporary = job.workdir is None
    where = Path(tempfile.mkdtemp(prefix="lunar-dqn-job.")) if temporary else Path(job.workdir)
    run = where / POPULATION
    try:
        if (run / rundir.TEST).is_file():  # trained to the end; the files were not taken yet
            result = result_from_test(run, configs)
            yield JobRun(result, run, result.env_steps)
            return
        fresh = not (run / rundir.CHECKPOINT).exists()
        if fresh and run.exists():  # stopped before its first checkpoint: nothing to keep
            shutil.rmtree(run)
        where.mkdir(parents=True, exist_ok=True)
        trainer = Trainer(configs, run, fresh=fresh, on_evaluation=on_evaluation, progress=progress)
        result = trainer.run(progress)
        yield JobRun(result, run, result.resumed_from)
    finally:
        if temporary:
            shutil.rmtree(where, ignore_errors=True)


def remove_stale(folder: Path, keep: Sequence[Job]) -> None:
    """Remove the work directories under ``folder`` that belong to none of ``keep`` (a kill's
    leftovers from another grouping: a different --population-size or --workers)."""
    wanted = {Path(j.workdir).name for j in keep if j.workdir is not None}
    if folder.is_dir():
        for entry in folder.iterdir():
            if entry.name not in wanted:
                shutil.rmtree(entry, ignore_errors=True) if entry.is_dir() else entry.unlink(missing_ok=True)


# ---------------------------------------------------------------------------------------------
# backends: each yields the work's results as jobs finish

Work = Callable[[Job, Callable[[Progress], None] | None], dict[str, Any]]  # work(job, progress) -> result
OnProgress = Callable[[int, Progress], None]  # (job index, its latest progress)


def run_jobs(jobs: list[Job], work: Work, *, backend: str = "local", workers: int = 1,
             address: str | None = None, on_progress: OnProgress | None = None) -> Iterator[dict[str, Any]]:
    """Run ``work(job, progress)`` for every job on ``backend``; yields each result as its job
    finishes. ``work`` must be a module-level function (worker processes and Ray import it)."""
    if backend not in BACKENDS:
        raise ConfigError(f"backend {backend!r} is invalid: expected one of {', '.join(BACKENDS)}")
    if not jobs:
        return iter(())
    if backend == "ray":
        cuda = any(c.get("device") == "cuda" for job in jobs for c in job.configs)
        return _run_ray(jobs, work, address, 1 if cuda else 0)
    if workers == 1:
        return (work(job, None if on_progress is None else _for_job(on_progress, job.index)) for job in jobs)
    return _run_processes(jobs, work, workers, on_progress)


def _for_job(on_progress: OnProgress, index: int) -> Callable[[Progress], None]:
    return lambda p: on_progress(index, p)


_PARENT: list[int] = []  # a pool worker's parent process id (set by _worker_init)


def _worker_init() -> None:
    from lunar_dqn import runtime

    runtime.apply_threads()  # one torch thread per worker process (the library's choice)
    _PARENT.append(os.getppid())


def _pool_task(job: Job, work: Work, queue: Any) -> dict[str, Any]:
    """A job in a pool worker: its progress goes to the parent's queue, and a parent that died
    (SIGKILL: no signal reaches the workers) makes the job checkpoint and stop."""
    def progress(p: Progress) -> None:
        if _PARENT and os.getppid() != _PARENT[0]:
            os.kill(os.getpid(), signal.SIGINT)
        if queue is not None:
            with contextlib.suppress(Exception):
                queue.put_nowait((job.index, p))

    return work(job, progress)


def _run_processes(jobs: list[Job], work: Work, workers: int,
                   on_progress: OnProgress | None) -> Iterator[dict[str, Any]]:
    """A process pool of ``workers`` spawned processes (one torch thread each)."""
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = mp.get_context("spawn")
    manager = ctx.Manager() if on_progress is not None else None
    queue = manager.Queue() if manager is not None else None
    stop = threading.Event()

    def drain() -> None:
        while not stop.is_set():
            try:
                index, update = queue.get(timeout=0.2)
            except Exception:  # noqa: BLE001  (queue.Empty, or the manager shutting down)
                continue
            on_progress(index, update)

    drainer = threading.Thread(target=drain, daemon=True) if queue is not None else None
    if drainer is not None:
        drainer.start()
    pool = ProcessPoolExecutor(max_workers=max(1, min(workers, len(jobs))), mp_context=ctx,
                               initializer=_worker_init)
    try:
        pending = {pool.submit(_pool_task, job, work, queue) for job in jobs}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                yield future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        stop.set()
        if drainer is not None:
            drainer.join()
        if manager is not None:
            manager.shutdown()


def _run_ray(jobs: list[Job], work: Work, address: str | None, gpus_per_task: float) -> Iterator[dict[str, Any]]:
    """Ray tasks with ``num_cpus=1`` (and ``num_gpus`` for CUDA runs), on the cluster at ``address``
    or on a local Ray started here (and stopped at the end)."""
    ray = import_ray()
    started_here = not ray.is_initialized()
    if started_here:
        try:
            ray.init(address=address or None, include_dashboard=False, log_to_driver=False,
                     configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise LunarDQNError(f"cannot connect to Ray at {address or 'a new local Ray'}: "
                                f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    refs: list[Any] = []
    try:
        remote = ray.remote(num_cpus=1, num_gpus=gpus_per_task, max_retries=1)(work)
        refs = [remote.remote(job, None) for job in jobs]
        while refs:
            done, refs = ray.wait(refs, num_returns=1)
            yield ray.get(done[0])
    finally:
        for ref in refs:
            with contextlib.suppress(Exception):
                ray.cancel(ref)
        if started_here:
            ray.shutdown()


def import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise LunarDQNError("the ray backend needs Ray, which is not installed: pip install 'lunar-dqn[ray]'") \
            from None
    return ray
