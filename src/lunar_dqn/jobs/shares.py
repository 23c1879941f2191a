"""One population over several worker processes: each trains a contiguous share of the agents.

A run of N agents with W workers is W ordinary runs side by side while it trains::

    RUN/config.yaml                every agent's config (as a one-process run writes it)
    RUN/workers/shards.json        {"shards": [[start, stop], ...]}: agents start..stop-1 per worker
    RUN/workers/<w>/               worker w's own run directory (its checkpoint, logs, events)

Each share is a job of :mod:`lunar_dqn.jobs` (a spawned process, one torch thread). An agent's
run depends only on its own config and seed, so its rows, weights and test are those of training
it alone. When every worker is done, their files are merged into RUN/ (agent columns shifted by
each worker's first agent, rows in a one-process run's order), test.json last, and RUN/workers/
goes. After Ctrl-C or SIGTERM (passed on to every worker: each checkpoints its share) ``resume``
continues every unfinished share in parallel, then merges.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lunar_dqn.config import Config
from lunar_dqn.errors import LunarDQNError, RunDirError, one_line_if_uncaught
from lunar_dqn.io import rundir
from lunar_dqn.jobs.backends import NO_GUARD, JobsFailed, LocalBackend, check_spawnable, run_jobs
from lunar_dqn.jobs.job import Job, even_split, train_job
from lunar_dqn.jobs.split import merge_runs
from lunar_dqn.training.population import budget_of
from lunar_dqn.training.progress import Progress, ProgressFn, Throttle
from lunar_dqn.training.trainer import TrainResult, result_from_test

WORKERS = "workers"
SHARDS = "workers/shards.json"


def train_sharded(configs: list[Config], run_dir: Path, workers: int, progress: ProgressFn | None) -> TrainResult:
    """Train ``configs`` (a checked population) into the new ``run_dir`` over ``workers`` processes."""
    from lunar_dqn.core.devices import resolve_device
    from lunar_dqn.core.envs import probe_env

    first = configs[0]
    check_spawnable()
    probe_env(first.env_id, first.env_kwargs)  # validate before anything is written
    resolve_device(first.device, first.hidden_sizes, len(configs))
    bounds = even_split(len(configs), workers)
    with rundir.claimed(run_dir, fresh=True):
        try:
            rundir.save_configs(run_dir, configs)
            rundir.write_json(run_dir / SHARDS, {"shards": [list(b) for b in bounds]})
            return _run(configs, run_dir, bounds, progress)
        except LunarDQNError:
            if not _any_checkpoint(run_dir, len(bounds)):
                # nothing to resume: take back what this start wrote, and claimed() the lock and folders
                (run_dir / rundir.CONFIG).unlink(missing_ok=True)
                shutil.rmtree(run_dir / WORKERS, ignore_errors=True)
            raise


def is_sharded(run_dir: Path) -> bool:
    """Whether ``run_dir`` is a run trained by several workers and not yet merged."""
    return (run_dir / SHARDS).is_file()


def resume_sharded(run_dir: Path, progress: ProgressFn | None) -> TrainResult:
    """Continue every unfinished worker of a sharded run from its checkpoint, then merge."""
    import json

    check_spawnable()
    configs = rundir.load_configs(run_dir)
    with rundir.claimed(run_dir, fresh=False, resumes_from=SHARDS):
        try:
            bounds = [(int(a), int(b)) for a, b in json.loads((run_dir / SHARDS).read_text())["shards"]]
        except (ValueError, KeyError, TypeError):
            raise RunDirError(f"{run_dir / SHARDS} is corrupt; train the run again") from None
        if not bounds or bounds[0][0] != 0 or bounds[-1][1] != len(configs) or \
                any(a >= b for a, b in bounds) or any(x[1] != y[0] for x, y in zip(bounds, bounds[1:], strict=False)):
            raise RunDirError(f"{run_dir / SHARDS} does not cover the {len(configs)} agents of config.yaml; "
                              "train the run again")
        return _run(configs, run_dir, bounds, progress)


def _shard_dir(run_dir: Path, w: int) -> Path:
    return run_dir / WORKERS / str(w)


def train_share(job: Job, progress: ProgressFn | None = None) -> dict[str, Any]:
    """Train (or resume) one share in its own run directory (a :mod:`lunar_dqn.jobs` work function)."""
    with train_job(job, progress) as done:
        return _share_result(job.index, done.result)


def _share_result(w: int, result: TrainResult) -> dict[str, Any]:
    return {"job": w, "interrupted": result.interrupted, "env_steps": result.env_steps, "episodes": result.episodes,
            "diverged": result.diverged, "notes": result.notes, "resumed_from": result.resumed_from}


def _run(configs: list[Config], run_dir: Path, bounds: list[tuple[int, int]],
         progress: ProgressFn | None) -> TrainResult:
    """A worker per unfinished share (signals passed on), their progress summed, merged at the end."""
    began = time.monotonic()
    results: dict[int, dict[str, Any]] = {}
    latest: dict[int, Progress] = {}
    jobs = []
    for w, (a, b) in enumerate(bounds):
        shard = _shard_dir(run_dir, w)
        if (shard / rundir.TEST).exists():
            results[w] = _share_result(w, result_from_test(shard, configs[a:b]))
            latest[w] = _finished_progress(configs[a:b], results[w])
        else:
            jobs.append(Job(w, [c.to_dict() for c in configs[a:b]], str(shard)))
    on_progress = None
    if progress is not None:
        throttle, show = Throttle(), progress

        def on_progress(w: int, p: Progress) -> None:
            if p.phase == "compile":
                show(p)
                return
            latest[w] = p
            if throttle.ready():
                show(_sum_progress(latest, bounds, configs))

    try:
        for result in run_jobs(jobs, train_share, LocalBackend(max(2, len(jobs))), on_progress):
            results[result["job"]] = result
    except JobsFailed as exc:
        hint = ""
        if exc.death:  # decided once every worker has stopped; a share without a checkpoint starts again
            hint = (f"; `lunar-dqn resume {run_dir}` continues from the last checkpoints"
                    if _any_checkpoint(run_dir, len(bounds)) else "; nothing was checkpointed yet, so train again")
        error = LunarDQNError(str(exc) + hint)
        raise (one_line_if_uncaught(error) if NO_GUARD in str(exc) else error) from None
    notes = list(dict.fromkeys(n for r in results.values() for n in r.get("notes", [])))
    # a worker that ended before it could report (a signal while it started) trained nothing yet
    blank = {"env_steps": 0, "episodes": 0, "diverged": False, "resumed_from": 0}
    per_agent = {key: [v for w, (a, b) in enumerate(bounds)
                       for v in results.get(w, {}).get(key, [blank[key]] * (b - a))] for key in blank}
    if len(results) < len(bounds) or any(r["interrupted"] for r in results.values()):
        return TrainResult(run_dir, configs, [None] * len(configs), per_agent["diverged"], True,
                           per_agent["env_steps"], per_agent["episodes"], time.monotonic() - began, notes,
                           resumed_from=per_agent["resumed_from"])
    if progress is not None:
        progress(_sum_progress(latest, bounds, configs))
    merge(run_dir, bounds, configs)
    result = result_from_test(run_dir, configs)
    result.notes, result.resumed_from = notes, per_agent["resumed_from"]
    return result


def _any_checkpoint(run_dir: Path, shares: int) -> bool:
    """Whether any of a sharded run's ``shares`` has checkpointed (then ``resume`` continues it)."""
    return any((_shard_dir(run_dir, w) / rundir.CHECKPOINT).exists() for w in range(shares))


def _finished_progress(configs: Sequence[Config], result: dict[str, Any]) -> Progress:
    """What a share finished before this resume contributes to the progress display."""
    budget = budget_of(configs)
    return Progress(episodes=sum(result["episodes"]), env_steps=sum(result["env_steps"]),
                    done_units=budget.done_units(result["episodes"], result["env_steps"]),
                    total_units=budget.total, unit=budget.unit, phase="test", agents=len(configs))


def _sum_progress(latest: dict[int, Progress], bounds: list[tuple[int, int]], configs: list[Config]) -> Progress:
    """One :class:`Progress` for the whole population from each worker's latest."""
    budget = budget_of(configs)
    return Progress.combine(list(latest.values()), total_units=budget.total, unit=budget.unit, expected=len(bounds))


def merge(run_dir: Path, bounds: list[tuple[int, int]], configs: list[Config]) -> dict[str, Any]:
    """Write RUN/'s files from the finished shares (:func:`lunar_dqn.jobs.split.merge_runs`;
    test.json last, then RUN/workers/ goes); the test."""
    dirs = [_shard_dir(run_dir, w) for w in range(len(bounds))]
    _, test = merge_runs(run_dir, dirs, [a for a, _ in bounds], configs, training=True)
    rundir.write_json(run_dir / rundir.TEST, test)  # last: the run is complete once it exists
    shutil.rmtree(run_dir / WORKERS, ignore_errors=True)
    return test
