"""One way to run many trainings: jobs, the grouping that makes them, the backends that run them.

``train --workers`` (its shares), the experiment runner (its populations of runs) and the tuner
(its populations of trials) all make a :class:`Job` per population (grouped by
:func:`group_by_shape`) and hand them to :func:`run_jobs` with a *work* function that trains the
job (:func:`train_job`) and turns its run directory into what the caller keeps, on a
:class:`Backend` (:func:`make_backend`): ``local`` (this process, or spawned worker processes) or
``ray``. A backend carries its own checks, its worker count and whether its jobs share the
caller's disk: a job named by its configs (:func:`resumable_job`) in a folder of that disk resumes
from its last checkpoint after a kill or a Ctrl-C; on Ray, whose nodes need not share a disk,
jobs work in temporary directories and start over.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import os
import re
import shutil
import signal
import tempfile
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

from lunar_dqn import rundir
from lunar_dqn.config import SHARED_FIELDS, Config
from lunar_dqn.errors import ConfigError, LunarDQNError
from lunar_dqn.progress import Progress

if TYPE_CHECKING:  # the trainer (torch) loads only when a job trains: `--help` stays fast
    from lunar_dqn.trainer import EvaluationFn, TrainResult

BACKENDS = ("local", "ray")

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
    from lunar_dqn.trainer import Trainer, result_from_test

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


# ---------------------------------------------------------------------------------------------
# backends: each yields the work's results as jobs finish

Work = Callable[[Job, Callable[[Progress], None] | None], dict[str, Any]]  # work(job, progress) -> result
OnProgress = Callable[[int, Progress], None]  # (job index, its latest progress)


class Backend(Protocol):
    """Where jobs run. ``workers``: jobs trained at once (what a plan's time estimate divides by);
    ``shares_disk``: whether a job may work in the caller's folder (and so resume there)."""

    name: str
    workers: int
    shares_disk: bool

    def run(self, jobs: list[Job], work: Work, on_progress: OnProgress | None) -> Iterator[dict[str, Any]]:
        """``work(job, progress)`` for every job; yields each result as its job finishes."""
        ...


def default_workers() -> int:
    """The one default worker count of train, experiment, reproduce and tune: every core."""
    return os.cpu_count() or 1


@dataclass(frozen=True)
class LocalBackend:
    """This machine: in this process (one worker) or at most ``workers`` spawned processes."""

    workers: int = 1
    name: str = "local"
    shares_disk: bool = True

    def run(self, jobs: list[Job], work: Work, on_progress: OnProgress | None) -> Iterator[dict[str, Any]]:
        if self.workers == 1:
            return _run_inline(jobs, work, on_progress)
        return _run_processes(jobs, work, self.workers, on_progress)


@dataclass(frozen=True)
class RayBackend:
    """Ray tasks of one CPU each on the cluster at ``address`` (None: a local Ray started here);
    as many at once as the cluster has CPUs, which the plan cannot know (it counts 1)."""

    address: str | None = None
    name: str = "ray"
    workers: int = 1
    shares_disk: bool = False

    def run(self, jobs: list[Job], work: Work, on_progress: OnProgress | None) -> Iterator[dict[str, Any]]:
        cuda = any(c.get("device") == "cuda" for job in jobs for c in job.configs)
        return _run_ray(jobs, work, self.address, 1 if cuda else 0)


def make_backend(name: str = "local", workers: int | None = None, address: str | None = None) -> Backend:
    """The backend ``name`` (``--backend``), checked before anything is written: a known name, at
    least one worker (``--workers``; default :func:`default_workers`), Ray importable for ``ray``."""
    if name not in BACKENDS:
        raise ConfigError(f"--backend {name!r} is invalid: expected one of {', '.join(BACKENDS)}")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers {workers} is invalid: expected at least 1 (1: one process)")
    if name == "ray":
        import_ray()
        return RayBackend(address)
    return LocalBackend(default_workers() if workers is None else workers)


def run_jobs(jobs: list[Job], work: Work, backend: Backend,
             on_progress: OnProgress | None = None) -> Iterator[dict[str, Any]]:
    """Run ``work(job, progress)`` for every job on ``backend``; yields each result as its job
    finishes. ``work`` must be a module-level function (worker processes and Ray import it)."""
    return backend.run(jobs, work, on_progress) if jobs else iter(())


def _run_inline(jobs: list[Job], work: Work, on_progress: OnProgress | None) -> Iterator[dict[str, Any]]:
    """One job after another in this process; a job that a signal interrupted ends the batch."""
    for job in jobs:
        result = work(job, None if on_progress is None else functools.partial(on_progress, job.index))
        yield result
        if result.get("interrupted"):
            return


# the exit code of a worker whose start re-ran the calling script's lunar_dqn.train (no
# ``if __name__ == "__main__":`` guard): the worker stops there, and the parent says why
REIMPORTED_EXIT = 3
NO_GUARD = ("the script that called lunar_dqn.train ran again in each worker process, which re-imports it; "
            "put the call under `if __name__ == \"__main__\":`, or leave out workers= to train in this process")
DEAD_GRACE_S = 2.0   # seconds a dead worker's last message may still take to arrive
RESEND_S = 1.0       # seconds between passing a stop signal on again (a worker may still be starting)


class JobsFailed(LunarDQNError):
    """A job failed (its error, a crash, or its worker's death); the others were stopped.
    ``death``: the first failure was a worker that died without a word (then a resume may help)."""

    def __init__(self, message: str, death: bool):
        super().__init__(message)
        self.death = death


def stop_if_reimported() -> None:
    """In a worker process that is still re-importing the caller's script (multiprocessing's
    spawn start), exit with :data:`REIMPORTED_EXIT` instead of training a second run."""
    import multiprocessing as mp

    if getattr(mp.current_process(), "_inheriting", False):
        raise SystemExit(REIMPORTED_EXIT)


def check_spawnable() -> None:
    """Refuse, before anything is written, to start workers that could not re-import the caller's
    main module: a script read from standard input (``python - < file``) has no file to re-read."""
    import sys

    main_file = getattr(sys.modules.get("__main__"), "__file__", None)
    if main_file is not None and not Path(main_file).exists():
        raise ConfigError(f"worker processes cannot start from a script read from {main_file} (each re-reads the "
                          "script from its file); save it to a file and run that, or leave out workers= "
                          "(or pass workers=1) to train in this process")


def resolve_workers(workers: int | None, jobs: int) -> int:
    """Worker processes for ``jobs`` things to do at once: ``workers`` (default: all cores), never more."""
    return max(1, min(make_backend("local", workers).workers, jobs))


def _worker(job: Job, work: Work, messages: Any, report: bool) -> None:
    """A job in a worker process; it tells the parent how it ended. A parent that died (SIGKILL:
    no signal reaches the workers) makes the job checkpoint and stop."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # until the Trainer's handler is in place (the parent resends)
    try:
        from lunar_dqn import runtime

        runtime.apply_threads()  # one torch thread per worker process (the library's choice)
        runtime.set_env_processes(1)  # and no helper process: the other workers have the cores
        parent = os.getppid()

        def progress(p: Progress) -> None:
            if os.getppid() != parent:
                os.kill(os.getpid(), signal.SIGINT)
            if report:
                messages.put(("progress", job.index, p))

        result = work(job, progress)
        if os.getppid() != parent:  # nobody reads the queue: a large result would block the exit
            messages.cancel_join_thread()
            return
        messages.put(("done", job.index, result))
    except LunarDQNError as exc:
        messages.put(("error", job.index, str(exc)))
    except BaseException:  # noqa: BLE001  (a bug: hand the parent the traceback)
        messages.put(("crash", job.index, traceback.format_exc()))


def _run_processes(jobs: list[Job], work: Work, workers: int,
                   on_progress: OnProgress | None) -> Iterator[dict[str, Any]]:
    """At most ``workers`` spawned worker processes at a time, one per job. SIGINT and SIGTERM
    are passed on to every worker (each checkpoints and stops; no new job starts); a job that
    fails stops the others and raises :class:`JobsFailed`; a phase-"compile" record is passed
    on once. After a stop, jobs that never started raise ``KeyboardInterrupt`` at the end."""
    import multiprocessing as mp
    import queue as queue_mod
    import time

    from lunar_dqn.trainer import catch_signals

    ctx = mp.get_context("spawn")
    messages = ctx.Queue()
    waiting = list(jobs)
    procs: dict[int, Any] = {}
    ended: set[int] = set()
    failures: list[str] = []
    stopping: list[int] = []
    last_sent = [0.0]
    first_is_death = False
    compile_said = False

    def live() -> list[tuple[int, Any]]:
        return [(i, p) for i, p in procs.items() if i not in ended]

    def pass_on() -> None:
        last_sent[0] = time.monotonic()
        for _, proc in live():
            if proc.is_alive():
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.pid, signal.SIGINT)

    def handler(signum: int, _frame: Any) -> None:
        stopping.append(signum)
        pass_on()

    def start_more() -> None:
        while waiting and not stopping and len(live()) < workers:
            job = waiting.pop(0)
            proc = ctx.Process(target=_worker, name=f"lunar-dqn-worker-{job.index}",
                               args=(job, work, messages, on_progress is not None))
            proc.start()
            procs[job.index] = proc

    old = catch_signals(handler)
    dead_since: dict[int, float] = {}
    try:
        start_more()
        while live():
            try:
                kind, index, payload = messages.get(timeout=0.2)
            except queue_mod.Empty:
                kind = ""
            if kind == "progress" and on_progress is not None and (payload.phase != "compile" or not compile_said):
                compile_said |= payload.phase == "compile"  # each worker builds the step: say it once
                on_progress(index, payload)
            elif kind == "done":
                ended.add(index)
                yield payload
            elif kind in ("error", "crash"):
                ended.add(index)
                failures.append(payload if kind == "error" else f"worker {index} failed: {_last_line(payload)}")
                if not stopping:
                    stopping.append(signal.SIGINT)  # the others checkpoint and stop
                    pass_on()
            now = time.monotonic()
            for index, proc in live():
                if proc.is_alive():
                    continue
                dead_since.setdefault(index, now)
                if now - dead_since[index] > DEAD_GRACE_S:
                    ended.add(index)
                    if not stopping:
                        first_is_death = not failures and proc.exitcode != REIMPORTED_EXIT
                        failures.append(_death(index, proc.exitcode))
                        stopping.append(signal.SIGTERM)
                        pass_on()
            if stopping and now - last_sent[0] > RESEND_S:
                pass_on()
            start_more()
    finally:
        if live():  # the loop failed (e.g. in a progress callback) or the consumer stopped: stop them too
            pass_on()
        for proc in procs.values():
            proc.join()
        for sig, previous in old.items():
            signal.signal(sig, previous)
    if failures:
        raise JobsFailed(failures[0], first_is_death)
    if waiting:  # a signal stopped the batch before these started
        raise KeyboardInterrupt


def _last_line(trace: str) -> str:
    """A worker's traceback in one line: the exception, and where it was raised."""
    lines = [line.strip() for line in trace.strip().splitlines() if line.strip()]
    where = [line for line in lines if line.startswith("File ")]
    at = re.match(r'File "([^"]+)", line (\d+)', where[-1]) if where else None
    return lines[-1] + (f" (at {Path(at[1]).name}:{at[2]})" if at else "") if lines else "no traceback"


def _death(index: int, exitcode: int | None) -> str:
    """One line for a worker that ended without a word: why, and where it can be told."""
    if exitcode == REIMPORTED_EXIT:
        return f"worker {index} could not start: {NO_GUARD}"
    if exitcode is not None and exitcode < 0:
        name = signal.Signals(-exitcode).name if -exitcode in signal.valid_signals() else str(-exitcode)
        return f"worker {index} was killed by {name}" + (" (out of memory?)" if exitcode == -signal.SIGKILL else "")
    return f"worker {index} stopped (exit code {exitcode})"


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
        remote = ray.remote(num_cpus=1, num_gpus=gpus_per_task, max_retries=1)(_ray_task)
        refs = [remote.remote(work, job) for job in jobs]
        while refs:
            done, refs = ray.wait(refs, num_returns=1)
            yield ray.get(done[0])
    finally:
        for ref in refs:
            with contextlib.suppress(Exception):
                ray.cancel(ref)
        if started_here:
            ray.shutdown()


def _ray_task(work: Work, job: Job) -> dict[str, Any]:
    """A job as a Ray task of one CPU: no helper process for its env pools either."""
    from lunar_dqn import runtime

    runtime.set_env_processes(1)
    return work(job, None)


def import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise LunarDQNError("the ray backend needs Ray, which is not installed: pip install 'lunar-dqn[ray]'") \
            from None
    return ray
