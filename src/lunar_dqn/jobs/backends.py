"""Where jobs run: one :class:`Backend` protocol, made and checked by :func:`make_backend`.

``local`` runs jobs in this process (one worker) or in spawned worker processes; ``ray`` as Ray
tasks. A backend carries its own checks, its worker count (the one default: every core) and
whether its jobs share the caller's disk (and so may resume there).
"""

from __future__ import annotations

import contextlib
import functools
import os
import re
import signal
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from lunar_dqn.core.stopping import requested
from lunar_dqn.errors import ConfigError, LunarDQNError, one_line_if_uncaught
from lunar_dqn.jobs.job import Job, OnProgress, Work, discard, remove_stale
from lunar_dqn.training.progress import Progress

BACKENDS = ("local", "ray")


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


def submit(todo: list[Job], work: Work, backend: Backend, folder: Path,
           file: Callable[[Job, dict[str, Any]], None], on_progress: OnProgress | None = None) -> bool:
    """The one submit-and-file loop of the experiment runner and the tuner: run ``todo`` on
    ``backend`` and hand each job's result to ``file(job, result)`` as it ends; a finished job's
    own run directory is removed then (its results are kept by then), an interrupted one's
    (``result["interrupted"]``: a signal) stays for the next attempt to resume. ``folder`` holds
    the jobs' run directories on a shared disk: a kill's leftovers that no job of ``todo``
    continues are removed first, and ``folder`` itself once it is empty. Returns whether a job was
    interrupted."""
    remove_stale(folder, todo)
    by_index = {job.index: job for job in todo}
    interrupted = False
    try:
        for result in run_jobs(todo, work, backend, on_progress):
            job = by_index[result["job"]]
            file(job, result)
            if result["interrupted"]:
                interrupted = True
            else:
                discard(job)
    finally:
        with contextlib.suppress(OSError):
            folder.rmdir()  # gone once empty; kept with what a rerun resumes
    return interrupted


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
        raise one_line_if_uncaught(ConfigError(
            f"worker processes cannot start from a script read from {main_file} (each re-reads the script from "
            "its file); save it to a file and run that, or leave out workers= (or pass workers=1) to train in "
            "this process"))


def resolve_workers(workers: int | None, jobs: int) -> int:
    """Worker processes for ``jobs`` things to do at once: ``workers`` (default: all cores), never more."""
    return max(1, min(make_backend("local", workers).workers, jobs))


def _worker(job: Job, work: Work, messages: Any, report: bool) -> None:
    """A job in a worker process; it tells the parent how it ended. A parent that died (SIGKILL:
    no signal reaches the workers) makes the job checkpoint and stop."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # until the Trainer's handler is in place (the parent resends)
    try:
        from lunar_dqn.core import runtime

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


class _Pool:
    """The spawned worker processes of one :func:`_run_processes` batch, and what the parent knows of them."""

    def __init__(self, jobs: list[Job], work: Work, workers: int, report: bool):
        import multiprocessing as mp

        self.ctx = mp.get_context("spawn")
        self.messages = self.ctx.Queue()
        self.waiting, self.work, self.workers, self.report = list(jobs), work, workers, report
        self.procs: dict[int, Any] = {}           # job index -> its worker process
        self.ended: set[int] = set()              # job indices whose worker said its last word or died
        self.dead_since: dict[int, float] = {}    # job index -> time.monotonic() its worker was first seen dead
        self.failures: list[str] = []
        self.stopping: list[int] = []             # the signals (or stand-ins for a failure) that stop the batch
        self.first_is_death = False
        self.last_sent = 0.0                      # time.monotonic() of the last stop passed on

    def live(self) -> list[tuple[int, Any]]:
        """(job index, process) of every worker that has not ended."""
        return [(i, p) for i, p in self.procs.items() if i not in self.ended]

    def pass_on(self) -> None:
        """SIGINT to every live worker: each checkpoints and stops."""
        self.last_sent = time.monotonic()
        for _, proc in self.live():
            if proc.is_alive():
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.pid, signal.SIGINT)

    def stop(self, signum: int) -> None:
        """Stop the batch for ``signum``: no new job starts, the live workers are told."""
        self.stopping.append(signum)
        self.pass_on()

    def start_more(self) -> None:
        """Start waiting jobs while fewer than ``workers`` run, unless the batch is stopping."""
        while self.waiting and not self.stopping and len(self.live()) < self.workers:
            job = self.waiting.pop(0)
            proc = self.ctx.Process(target=_worker, name=f"lunar-dqn-worker-{job.index}",
                                    args=(job, self.work, self.messages, self.report))
            proc.start()
            self.procs[job.index] = proc

    def fail(self, index: int, message: str) -> None:
        """Job ``index`` failed (``message``: one line): the others checkpoint and stop."""
        self.ended.add(index)
        self.failures.append(message)
        if not self.stopping:
            self.stop(signal.SIGINT)

    def tend(self) -> None:
        """After each wait for a message: end the workers dead for over :data:`DEAD_GRACE_S` (the first
        death stops the batch as a failure), pass a stop on again every :data:`RESEND_S`, start more jobs."""
        now = time.monotonic()
        for index, proc in self.live():
            if proc.is_alive():
                continue
            self.dead_since.setdefault(index, now)
            if now - self.dead_since[index] > DEAD_GRACE_S:
                self.ended.add(index)
                if not self.stopping:
                    self.first_is_death = not self.failures and proc.exitcode != REIMPORTED_EXIT
                    self.failures.append(_death(index, proc.exitcode))
                    self.stop(signal.SIGTERM)
        if self.stopping and now - self.last_sent > RESEND_S:
            self.pass_on()
        self.start_more()


def _run_processes(jobs: list[Job], work: Work, workers: int,
                   on_progress: OnProgress | None) -> Iterator[dict[str, Any]]:
    """At most ``workers`` spawned worker processes at a time, one per job. SIGINT and SIGTERM
    are passed on to every worker (each checkpoints and stops; no new job starts); a job that
    fails stops the others and raises :class:`JobsFailed`; a phase-"compile" record is passed
    on once. After a stop, jobs that never started raise ``KeyboardInterrupt`` at the end."""
    import queue

    from lunar_dqn.core.stopping import catch_signals

    pool = _Pool(jobs, work, workers, on_progress is not None)
    compile_said = False

    def handler(signum: int, _frame: Any) -> None:
        requested(signum)  # the front end says it heard, at once (the workers stop at their next step)
        pool.stop(signum)

    old = catch_signals(handler)
    try:
        pool.start_more()
        while pool.live():
            try:
                kind, index, payload = pool.messages.get(timeout=0.2)
            except queue.Empty:
                kind = ""
            if kind == "progress" and on_progress is not None and (payload.phase != "compile" or not compile_said):
                compile_said |= payload.phase == "compile"  # each worker builds the step: say it once
                on_progress(index, payload)
            elif kind == "done":
                pool.ended.add(index)
                yield payload
            elif kind in ("error", "crash"):
                pool.fail(index, payload if kind == "error" else f"worker {index} failed: {_last_line(payload)}")
            pool.tend()
    finally:
        if pool.live():  # the loop failed (e.g. in a progress callback) or the consumer stopped: stop them too
            pool.pass_on()
        for proc in pool.procs.values():
            proc.join()
        for sig, previous in old.items():
            signal.signal(sig, previous)
    if pool.failures:
        raise JobsFailed(pool.failures[0], pool.first_is_death)
    if pool.waiting:  # a signal stopped the batch before these started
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
    from lunar_dqn.core import runtime

    runtime.set_env_processes(1)
    return work(job, None)


def import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise LunarDQNError("the ray backend needs Ray, which is not installed: pip install 'lunar-dqn[ray]'") \
            from None
    return ray
