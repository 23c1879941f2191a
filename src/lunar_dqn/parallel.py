"""One population over several worker processes: each trains a contiguous share of the agents.

A run of N agents with W workers is W ordinary runs side by side while it trains::

    RUN/config.yaml                every agent's config (as a one-process run writes it)
    RUN/workers/shards.json        {"shards": [[start, stop], ...]}: agents start..stop-1 per worker
    RUN/workers/<w>/               worker w's own run directory (its checkpoint, logs, events)

Each worker is a spawned process with one torch thread that trains its agents as one population
(:class:`lunar_dqn.trainer.Trainer`). An agent's run depends only on its own config and seed, so its
rows, weights and test are those of training it alone. When every worker is done, their files are
merged into RUN/ (agent columns shifted by each worker's first agent, rows ordered as one process
writes them: by env step, then agent), test.json is written last, and RUN/workers/ is removed.
Ctrl-C or SIGTERM reaches every worker (the parent passes it on), each checkpoints its share, and
``resume`` continues every unfinished share in parallel, then merges.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_mod
import re
import shutil
import signal
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

from lunar_dqn import rundir
from lunar_dqn.batch import even_split
from lunar_dqn.config import Config
from lunar_dqn.errors import ConfigError, LunarDQNError, RunDirError
from lunar_dqn.progress import Progress, ProgressFn, Throttle
from lunar_dqn.trainer import TrainResult, catch_signals, result_from_test

WORKERS = "workers"
SHARDS = "workers/shards.json"
DEAD_GRACE_S = 2.0   # seconds a dead worker's last message may still take to arrive
RESEND_S = 1.0       # seconds between passing a stop signal on again (a worker may still be starting)


# the exit code of a worker whose start re-ran the calling script's lunar_dqn.train (no
# ``if __name__ == "__main__":`` guard): the worker stops there, and the parent says why
REIMPORTED_EXIT = 3
NO_GUARD = ("the script that called lunar_dqn.train ran again in each worker process, which re-imports it; "
            "put the call under `if __name__ == \"__main__\":`, or leave out workers= to train in this process")


def stop_if_reimported() -> None:
    """In a worker process that is still re-importing the caller's script (multiprocessing's
    spawn start), exit with :data:`REIMPORTED_EXIT` instead of training a second run."""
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


def resolve_workers(workers: int | None, agents: int) -> int:
    """Worker processes for ``agents`` agents: ``workers`` (default: all cores), never more than agents."""
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers {workers} is invalid: expected at least 1 (1: one process)")
    wanted = (os.cpu_count() or 1) if workers is None else workers
    return max(1, min(wanted, agents))


def is_sharded(run_dir: Path) -> bool:
    """Whether ``run_dir`` is a run trained by several workers and not yet merged."""
    return (run_dir / SHARDS).is_file()


def train_sharded(configs: list[Config], run_dir: Path, workers: int, progress: ProgressFn | None) -> TrainResult:
    """Train ``configs`` (a checked population) into the new ``run_dir`` over ``workers`` processes."""
    from lunar_dqn.devices import resolve_device
    from lunar_dqn.envs import probe_env

    first = configs[0]
    check_spawnable()
    probe_env(first.env_id, first.env_kwargs)  # validate before anything is written
    resolve_device(first.device, first.hidden_sizes, len(configs))
    existed = run_dir.exists()
    rundir.prepare_new(run_dir)
    lock = rundir.RunLock(run_dir)
    bounds = even_split(len(configs), workers)
    try:
        rundir.save_configs(run_dir, configs)
        rundir.write_json(run_dir / SHARDS, {"shards": [list(b) for b in bounds]})
        return _run(configs, run_dir, bounds, progress)
    except LunarDQNError:
        if not _any_checkpoint(run_dir, len(bounds)):
            _remove_unstarted(run_dir, existed)  # nothing to resume: leave the directory as it was
        raise
    finally:
        lock.release()


def _remove_unstarted(run_dir: Path, keep_dir: bool) -> None:
    """Remove what :func:`train_sharded` wrote before any worker checkpointed (config.yaml,
    workers/, the lock): a failed start leaves nothing to resume, and the same --out works again."""
    shutil.rmtree(run_dir / WORKERS, ignore_errors=True)
    for name in (rundir.CONFIG, rundir.LOCK):
        (run_dir / name).unlink(missing_ok=True)
    if not keep_dir:
        try:
            run_dir.rmdir()
        except OSError:  # something else appeared in it: leave it
            pass


def resume_sharded(run_dir: Path, progress: ProgressFn | None) -> TrainResult:
    """Continue every unfinished worker of a sharded run from its checkpoint, then merge."""
    import json

    check_spawnable()
    configs = rundir.load_configs(run_dir)
    lock = rundir.RunLock(run_dir)
    try:
        if (run_dir / rundir.TEST).exists():
            raise RunDirError(f"{run_dir} is already complete ({rundir.TEST} exists); nothing to resume")
        try:
            bounds = [(int(a), int(b)) for a, b in json.loads((run_dir / SHARDS).read_text())["shards"]]
        except (ValueError, KeyError, TypeError):
            raise RunDirError(f"{run_dir / SHARDS} is corrupt; train the run again") from None
        if not bounds or bounds[0][0] != 0 or bounds[-1][1] != len(configs) or \
                any(a >= b for a, b in bounds) or any(x[1] != y[0] for x, y in zip(bounds, bounds[1:], strict=False)):
            raise RunDirError(f"{run_dir / SHARDS} does not cover the {len(configs)} agents of config.yaml; "
                              "train the run again")
        return _run(configs, run_dir, bounds, progress)
    finally:
        lock.release()


# ---------------------------------------------------------------------------------------------
# the workers


def _shard_dir(run_dir: Path, w: int) -> Path:
    return run_dir / WORKERS / str(w)


def _worker(w: int, shard: str, config_dicts: list[dict[str, Any]], messages: Any, report: bool) -> None:
    """Train (or resume) one share in its own run directory; tell the parent how it ended."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # until the Trainer's handler is in place (the parent resends)
    try:
        from lunar_dqn.trainer import Trainer

        configs = [Config.from_dict(c) for c in config_dicts]
        where = Path(shard)
        fresh = not (where / rundir.CHECKPOINT).exists()
        if fresh and where.exists():  # killed before its first checkpoint: start the share again
            shutil.rmtree(where)
        parent = os.getppid()

        def progress(p: Progress) -> None:
            if os.getppid() != parent:  # the parent died (SIGKILL): checkpoint and stop
                os.kill(os.getpid(), signal.SIGINT)
            if report:
                messages.put(("progress", w, p))

        result = Trainer(configs, where, fresh=fresh, progress=progress).run(progress)
        messages.put(("done", w, {"interrupted": result.interrupted, "env_steps": result.env_steps,
                                  "episodes": result.episodes, "diverged": result.diverged, "notes": result.notes,
                                  "resumed_from": result.resumed_from}))
    except LunarDQNError as exc:
        messages.put(("error", w, str(exc)))
    except BaseException:  # noqa: BLE001  (a bug: hand the parent the traceback)
        messages.put(("crash", w, traceback.format_exc()))


def _run(configs: list[Config], run_dir: Path, bounds: list[tuple[int, int]],
         progress: ProgressFn | None) -> TrainResult:
    """Start a worker per unfinished share, pass signals on, sum their progress, merge at the end."""
    began = time.monotonic()
    ctx = mp.get_context("spawn")
    messages = ctx.Queue()
    procs: dict[int, Any] = {}
    results: dict[int, dict[str, Any]] = {}
    latest: dict[int, Progress] = {}
    failures: list[str] = []
    for w, (a, b) in enumerate(bounds):
        shard = _shard_dir(run_dir, w)
        if (shard / rundir.TEST).exists():
            results[w] = _finished_share(shard)
            latest[w] = _finished_progress(configs[a:b], results[w])
            continue
        proc = ctx.Process(target=_worker, name=f"lunar-dqn-worker-{w}",
                           args=(w, str(shard), [c.to_dict() for c in configs[a:b]], messages, progress is not None))
        proc.start()
        procs[w] = proc
    stopping: list[int] = []
    last_sent = [0.0]

    def pass_on() -> None:
        last_sent[0] = time.monotonic()
        for w, proc in procs.items():
            if w not in results and proc.is_alive():
                try:
                    os.kill(proc.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass

    def handler(signum: int, _frame: Any) -> None:
        stopping.append(signum)
        pass_on()

    old = catch_signals(handler)
    dead_since: dict[int, float] = {}
    said: list[str] = []  # the compile note, once passed on
    first_is_death = False  # the first failure is a worker's death: it gets what to do next
    throttle = Throttle()
    try:
        while len(results) < len(bounds):
            try:
                kind, w, payload = messages.get(timeout=0.2)
            except queue_mod.Empty:
                kind = ""
            if kind == "progress" and payload.phase == "compile":  # each worker builds: say it once
                if progress is not None and not said:
                    said.append(payload.note)
                    progress(payload)
            elif kind == "progress":
                latest[w] = payload
            elif kind == "done":
                results[w] = payload
            elif kind in ("error", "crash"):
                results[w] = {"interrupted": True, "failed": True}
                failures.append(payload if kind == "error" else f"worker {w} failed: {_last_line(payload)}")
                if not stopping:
                    stopping.append(signal.SIGINT)  # the others checkpoint and stop
                    pass_on()
            now = time.monotonic()
            for w, proc in procs.items():
                if w in results or proc.is_alive():
                    continue
                dead_since.setdefault(w, now)
                if now - dead_since[w] > DEAD_GRACE_S:
                    results[w] = {"interrupted": True, "failed": True}
                    if not stopping:
                        first_is_death = not failures and proc.exitcode != REIMPORTED_EXIT
                        failures.append(_death(w, proc.exitcode))
                        stopping.append(signal.SIGTERM)
                        pass_on()
            if stopping and now - last_sent[0] > RESEND_S:
                pass_on()
            if progress is not None and latest and throttle.ready():
                progress(_sum_progress(latest, bounds, configs))
    finally:
        if len(results) < len(bounds):  # the loop failed (e.g. in the progress callback): stop them too
            pass_on()
        for proc in procs.values():
            proc.join()
        for sig, previous in old.items():
            signal.signal(sig, previous)
    if failures:
        raise LunarDQNError(failures[0] + (f"; {_what_next(run_dir, len(bounds))}" if first_is_death else ""))
    notes = list(dict.fromkeys(n for r in results.values() for n in r.get("notes", [])))
    # a worker that died before it could report (a signal while it started) trained nothing yet
    blank = {"env_steps": 0, "episodes": 0, "diverged": False, "resumed_from": 0}
    per_agent = {key: [v for w, (a, b) in enumerate(bounds) for v in results[w].get(key, [blank[key]] * (b - a))]
                 for key in blank}
    if any(r["interrupted"] for r in results.values()):
        return TrainResult(run_dir, configs, [None] * len(configs), per_agent["diverged"], True,
                           per_agent["env_steps"], per_agent["episodes"], time.monotonic() - began, notes,
                           resumed_from=per_agent["resumed_from"])
    if progress is not None:
        progress(_sum_progress(latest, bounds, configs))
    merge(run_dir, bounds, configs)
    result = result_from_test(run_dir, configs)
    result.notes, result.resumed_from = notes, per_agent["resumed_from"]
    return result


def _last_line(trace: str) -> str:
    """A worker's traceback in one line: the exception, and where it was raised."""
    lines = [line.strip() for line in trace.strip().splitlines() if line.strip()]
    where = [line for line in lines if line.startswith("File ")]
    at = re.match(r'File "([^"]+)", line (\d+)', where[-1]) if where else None
    return lines[-1] + (f" (at {Path(at[1]).name}:{at[2]})" if at else "") if lines else "no traceback"


def _death(w: int, exitcode: int | None) -> str:
    """One line for a worker that ended without a word: why, and where it can be told."""
    if exitcode == REIMPORTED_EXIT:
        return f"worker {w} could not start: {NO_GUARD}"
    if exitcode is not None and exitcode < 0:
        name = signal.Signals(-exitcode).name if -exitcode in signal.valid_signals() else str(-exitcode)
        return f"worker {w} was killed by {name}" + (" (out of memory?)" if exitcode == -signal.SIGKILL else "")
    return f"worker {w} stopped (exit code {exitcode})"


def _any_checkpoint(run_dir: Path, shares: int) -> bool:
    """Whether any of a sharded run's ``shares`` has checkpointed (then ``resume`` continues it)."""
    return any((_shard_dir(run_dir, w) / rundir.CHECKPOINT).exists() for w in range(shares))


def _what_next(run_dir: Path, shares: int) -> str:
    """What to do after a worker died, decided once every worker has stopped: resume where any
    share checkpointed (a share without a checkpoint starts again there), else train again."""
    if _any_checkpoint(run_dir, shares):
        return f"`lunar-dqn resume {run_dir}` continues from the last checkpoints"
    return "nothing was checkpointed yet, so train again"


def _finished_share(shard: Path) -> dict[str, Any]:
    agents = rundir.read_test(shard)["agents"]
    steps = [a["env_steps"] for a in agents]
    return {"interrupted": False, "env_steps": steps, "episodes": [a["episodes"] for a in agents],
            "diverged": [a["diverged"] for a in agents], "notes": [], "resumed_from": steps}


def _finished_progress(configs: Sequence[Config], result: dict[str, Any]) -> Progress:
    """What a share finished before this resume contributes to the progress display."""
    units = result["episodes"] if configs[0].budget[0] == "episodes" else result["env_steps"]
    budget = [c.budget[1] for c in configs]
    return Progress(episodes=sum(result["episodes"]), env_steps=sum(result["env_steps"]),
                    done_units=sum(min(u, b) for u, b in zip(units, budget, strict=True)), total_units=sum(budget),
                    unit=_unit(configs), phase="test", agents=len(configs))


def _unit(configs: Sequence[Config]) -> str:
    return "episode" if configs[0].budget[0] == "episodes" else "step"


def _sum_progress(latest: dict[int, Progress], bounds: list[tuple[int, int]], configs: list[Config]) -> Progress:
    """One :class:`Progress` for the whole population from each worker's latest."""
    return Progress.combine(list(latest.values()), total_units=sum(c.budget[1] for c in configs),
                            unit=_unit(configs), expected=len(bounds))


# ---------------------------------------------------------------------------------------------
# merging the shares into the run directory


def merge(run_dir: Path, bounds: list[tuple[int, int]], configs: list[Config]) -> dict[str, Any]:
    """Write RUN/'s files from the finished shares (test.json last, then RUN/workers/ goes); the test."""
    from lunar_dqn.checkpoint import load_checkpoint, load_model, save_checkpoint, save_model
    from lunar_dqn.memory import widen_rings
    from lunar_dqn.plots import learning_curve

    dirs = [_shard_dir(run_dir, w) for w in range(len(bounds))]
    offsets = [a for a, _ in bounds]
    sizes = {name: rundir.merge_csv(run_dir / name, [d / name for d in dirs], offsets)
             for name in (rundir.EPISODES, rundir.EVALUATIONS)}
    models = [load_model(d / rundir.MODEL) for d in dirs]
    save_model(run_dir / rundir.MODEL, torch.cat([m[0] for m in models]), models[0][1], configs)
    checkpoints = [load_checkpoint(d / rundir.CHECKPOINT) for d in dirs]
    shares = widen_rings([c[0] for c in checkpoints], "memory_")  # side rings of differing widths
    tensors = {name: torch.cat([share[name] for share in shares]) if t.dim() else t
               for name, t in shares[0].items()}
    state = _merge_state([c[1] for c in checkpoints])
    state["episodes_csv_bytes"], state["evaluations_csv_bytes"] = sizes[rundir.EPISODES], sizes[rundir.EVALUATIONS]
    save_checkpoint(run_dir / rundir.CHECKPOINT, tensors, state)
    _merge_events(run_dir, dirs, offsets, bounds)
    _merge_videos(run_dir, dirs, offsets)
    tests = [rundir.read_test(d) for d in dirs]
    agents = [dict(entry, agent=offset + entry["agent"])
              for t, offset in zip(tests, offsets, strict=True) for entry in t["agents"]]
    test = {"wall_s": max(t["wall_s"] for t in tests), "agents": agents}
    learning_curve(run_dir / rundir.EPISODES, run_dir / rundir.CURVE, test)  # test.json is not written yet
    rundir.write_json(run_dir / rundir.TEST, test)  # last: the run is complete once it exists
    shutil.rmtree(run_dir / WORKERS, ignore_errors=True)
    return test


def _merge_state(states: list[Any]) -> Any:
    """Per-agent lists joined in agent order, dicts merged key by key, other values the shares'
    common value (or the largest, for counters such as wall_s)."""
    head = states[0]
    if isinstance(head, dict):
        return {key: _merge_state([s[key] for s in states]) for key in head}
    if isinstance(head, list):
        return [v for s in states for v in s]
    if all(s == head for s in states):
        return head
    return max(states)


def _merge_events(run_dir: Path, dirs: list[Path], offsets: list[int], bounds: list[tuple[int, int]]) -> None:
    """The shares' TensorBoard scalars under the whole population's tags (``agent<k>/...``; each
    worker's steps/s as ``worker<w>/steps_per_second``), in one events file in RUN/."""
    from tensorboard.backend.event_processing.event_accumulator import SCALARS, EventAccumulator
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(run_dir))
    try:
        for w, (where, offset) in enumerate(zip(dirs, offsets, strict=True)):
            alone = bounds[w][1] - bounds[w][0] == 1
            events = EventAccumulator(str(where), size_guidance={SCALARS: 0})  # all of them, purges applied
            events.Reload()
            for tag in events.Tags()[SCALARS]:
                group, _, name = tag.partition("/")
                if name == "steps_per_second":
                    new = f"worker{w}/{name}"
                elif alone:
                    new = f"agent{offset}/{name}"
                else:
                    new = f"agent{offset + int(group.removeprefix('agent'))}/{name}"
                for event in events.Scalars(tag):
                    writer.add_scalar(new, event.value, event.step, walltime=event.wall_time)
    finally:
        writer.close()


def _merge_videos(run_dir: Path, dirs: list[Path], offsets: list[int]) -> None:
    """videos/agent<k>-step<n>.mp4 of each share, renamed to the agent's index in the population."""
    for where, offset in zip(dirs, offsets, strict=True):
        for video in sorted((where / rundir.VIDEOS).glob("agent*-step*.mp4")):
            match = re.fullmatch(r"agent(\d+)(-step\d+\.mp4)", video.name)
            if match:
                (run_dir / rundir.VIDEOS).mkdir(exist_ok=True)
                os.replace(video, run_dir / rundir.VIDEOS / f"agent{offset + int(match[1])}{match[2]}")
