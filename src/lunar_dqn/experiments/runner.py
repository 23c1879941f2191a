"""Run experiments: group runs into populations, train them on a backend, file each run's results.

Layout of an experiment directory::

    DIR/experiment.yaml      every experiment run here: its spec, settings and run ids
    DIR/runs/<run-id>/       one completed run (config.yaml, episodes.csv, evaluations.csv,
                             test.json, model.safetensors, learning_curve.png)
    DIR/tmp/                 work in progress (removed at the next start)

A run directory appears only complete (written under tmp/, then renamed), so a rerun after a
crash trains exactly the runs whose directory is missing. Runs that share shapes
(:data:`lunar_dqn.config.SHARED_FIELDS`) train together as one population; since an agent's
results depend only on its own config and seed, splitting a population's files per agent gives
the same files as training each run alone.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from lunar_dqn import rundir
from lunar_dqn.config import SHARED_FIELDS, Config
from lunar_dqn.errors import LunarDQNError, RunDirError
from lunar_dqn.experiments.specs import Run, Spec, SpecError
from lunar_dqn.progress import ProgressDisplay

MANIFEST = "experiment.yaml"
RUNS = "runs"
TMP = "tmp"
DEFAULT_POPULATION = 12
RUN_FILES = (rundir.CONFIG, rundir.EPISODES, rundir.EVALUATIONS, rundir.TEST, rundir.MODEL, rundir.CURVE)
BACKENDS = ("local", "ray")


@dataclass
class Expansion:
    """One experiment as it will run: its spec, the settings given and its runs."""

    spec: Spec
    runs: list[Run]
    seeds: int
    overrides: dict[str, Any]


@dataclass
class Plan:
    experiments: list[Expansion]
    runs: list[Run]                   # unique runs (an id shared by two experiments appears once)
    populations: list[list[Run]]      # the runs still to train, grouped

    @property
    def total(self) -> int:
        return sum(len(e.runs) for e in self.experiments)


@dataclass
class RunSummary:
    out: Path
    trained: list[str] = field(default_factory=list)     # run ids trained now
    skipped: list[str] = field(default_factory=list)     # already complete
    interrupted: bool = False
    wall_s: float = 0.0


def shape_key(config: Config) -> str:
    """Runs with the same key may share a population."""
    shared = {name: getattr(config, name) for name in SHARED_FIELDS}
    shared["budget"] = config.budget[0]
    return json.dumps(shared, sort_keys=True, default=list)


def group_runs(runs: list[Run], max_size: int = DEFAULT_POPULATION, min_groups: int = 1) -> list[list[Run]]:
    """Populations of runs sharing :func:`shape_key`, at most ``max_size`` each, split evenly, and
    split further (while a population has more than one run) until there are ``min_groups``, so
    that every worker has something to do."""
    if max_size < 1:
        raise SpecError(f"--population-size {max_size} is invalid: expected at least 1")
    by_shape: dict[str, list[Run]] = {}
    for run in runs:
        by_shape.setdefault(shape_key(run.config), []).append(run)
    counts = {key: math.ceil(len(group) / max_size) for key, group in by_shape.items()}
    while sum(counts.values()) < min_groups:
        splittable = [k for k in counts if counts[k] < len(by_shape[k])]
        if not splittable:
            break
        widest = max(splittable, key=lambda k: len(by_shape[k]) / counts[k])
        counts[widest] += 1
    out: list[list[Run]] = []
    for key, group in by_shape.items():
        n = counts[key]
        size, extra = divmod(len(group), n)
        start = 0
        for i in range(n):
            stop = start + size + (1 if i < extra else 0)
            out.append(group[start:stop])
            start = stop
    return out


def plan(specs: list[Spec], out: str | Path | None = None, seeds: int | None = None,
         overrides: dict[str, Any] | None = None, population_size: int = DEFAULT_POPULATION,
         workers: int = 1) -> Plan:
    """Expand ``specs`` and group the runs not yet complete in ``out`` (all runs without ``out``)."""
    expansions = []
    for spec in specs:
        expansions.append(Expansion(spec, spec.expand(seeds, overrides), spec.seeds if seeds is None else seeds,
                                    dict(overrides or {})))
    unique: dict[str, Run] = {}
    for exp in expansions:
        for run in exp.runs:
            unique.setdefault(run.id, run)
    runs = list(unique.values())
    pending = [r for r in runs if out is None or not is_complete(Path(out), r.id)]
    return Plan(expansions, runs, group_runs(pending, population_size, workers))


def is_complete(out: Path, run_id: str) -> bool:
    return (out / RUNS / run_id / rundir.TEST).is_file()


# ---------------------------------------------------------------------------------------------
# the experiment directory


def _manifest_entry(exp: Expansion) -> dict[str, Any]:
    return {"title": exp.spec.title, "seeds": exp.seeds, "set": exp.overrides, "spec": exp.spec.raw,
            "runs": [{"id": r.id, "variant": r.variant, "seed": r.seed} for r in exp.runs]}


def read_manifest(out: Path) -> dict[str, Any]:
    """DIR/experiment.yaml: ``{"experiments": {name: entry}}`` (empty if none yet)."""
    path = out / MANIFEST
    if not path.is_file():
        return {"experiments": {}}
    try:
        data = yaml.safe_load(path.read_text())
        if not isinstance(data, dict) or not isinstance(data.get("experiments"), dict):
            raise ValueError
        return data
    except (yaml.YAMLError, ValueError, UnicodeDecodeError):
        raise RunDirError(f"{path} is not an experiment manifest; it may be corrupt. "
                          "Use a new --out") from None


def record(out: Path, expansions: list[Expansion]) -> None:
    """Add the experiments to DIR/experiment.yaml, refusing one recorded there with other runs."""
    manifest = read_manifest(out)
    known = manifest["experiments"]
    for exp in expansions:
        entry = _manifest_entry(exp)
        old = known.get(exp.spec.name)
        if old is not None and [r["id"] for r in old.get("runs", [])] != [r["id"] for r in entry["runs"]]:
            raise RunDirError(
                f"{out} already holds experiment {exp.spec.name} with other runs ({len(old.get('runs', []))} "
                f"recorded, {len(entry['runs'])} now): its spec, --seeds or --set changed "
                f"({what_changed(old, entry)}). Use a new --out, or rerun with the same spec and options")
        known[exp.spec.name] = entry
    out.mkdir(parents=True, exist_ok=True)
    rundir.write_atomic(out / MANIFEST, yaml.safe_dump(manifest, sort_keys=False, allow_unicode=True).encode())


def what_changed(old: dict[str, Any], new: dict[str, Any]) -> str:
    """Which options differ between a recorded manifest entry and a new one, e.g.
    "--seeds 2 → 3; --set episodes: 5 → 10; spec key axes"."""
    parts = []
    if old.get("seeds") != new.get("seeds"):
        parts.append(f"--seeds {old.get('seeds')} → {new.get('seeds')}")
    before, after = old.get("set") or {}, new.get("set") or {}
    for key in sorted(set(before) | set(after)):
        if before.get(key, "unset") != after.get(key, "unset"):
            parts.append(f"--set {key}: {before.get(key, 'unset')} → {after.get(key, 'unset')}")
    spec_before, spec_after = old.get("spec") or {}, new.get("spec") or {}
    keys = [k for k in dict.fromkeys([*spec_before, *spec_after]) if spec_before.get(k) != spec_after.get(k)]
    if keys:
        parts.append(f"spec {'keys' if len(keys) > 1 else 'key'} {', '.join(keys)}")
    return "; ".join(parts) or "the runs' configs differ"


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """One runner per experiment directory at a time (the lock dies with its process; a refusal
    names the process that holds it)."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunDirError(f"cannot write to {out}: {exc.strerror}; choose another --out") from None
    lock = rundir.RunLock(out)
    try:
        yield
    finally:
        lock.release()


def file_run(out: Path, run_id: str, files: dict[str, bytes]) -> bool:
    """Write one run's files under tmp/ and rename the folder to runs/<run-id>; False if that run
    was already there (the existing one is kept untouched)."""
    final = out / RUNS / run_id
    if final.exists():
        return False
    (out / RUNS).mkdir(parents=True, exist_ok=True)
    (out / TMP).mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=out / TMP, prefix=f"{run_id}."))
    for name, data in files.items():
        rundir.write_atomic(staging / name, data)
    try:
        os.rename(staging, final)
    except OSError:
        shutil.rmtree(staging, ignore_errors=True)
        return False
    return True


# ---------------------------------------------------------------------------------------------
# the work of one population (runs in a worker process, local or on a Ray node)


def train_population(task: dict[str, Any], progress: Callable[[dict[str, Any]], None] | None = None
                     ) -> dict[str, Any]:
    """Train one population and split its run directory per agent.

    Args:
        task: ``{"population": int, "run_ids": [...], "configs": [config dicts], "workdir": str | None}``.
        progress: called with ``{"population", "done", "total", "env_steps"}`` about twice a second.

    Returns:
        ``{"population", "interrupted", "runs": [{"id", "env_steps", "files": {name: bytes}}]}``.
    """
    from lunar_dqn.train import train
    configs = [Config.from_dict(c) for c in task["configs"]]
    workdir = task.get("workdir")
    if workdir:
        Path(workdir).mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=workdir, prefix=f"population-{task['population']}."))
    pid = task["population"]

    def report(p: Any) -> None:
        if progress is not None:
            progress({"population": pid, "done": p.done_units, "total": p.total_units, "env_steps": p.env_steps})

    try:
        result = train(configs, tmp / "population", progress=report, workers=1)  # this is a worker already
        if result.interrupted:
            return {"population": pid, "interrupted": True, "runs": []}
        runs = []
        for k, rid in enumerate(task["run_ids"]):
            files = split_agent(tmp / "population", k, tmp / rid)
            runs.append({"id": rid, "env_steps": int(result.env_steps[k]), "files": files})
        return {"population": pid, "interrupted": False, "runs": runs}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def split_agent(population_dir: Path, k: int, dest: Path) -> dict[str, bytes]:
    """The files agent ``k`` of a population would have had as a run of its own (agent column 0)."""
    from lunar_dqn.checkpoint import load_model, save_model
    from lunar_dqn.plots import learning_curve

    dest.mkdir(parents=True, exist_ok=True)
    configs = rundir.load_configs(population_dir)
    rundir.save_configs(dest, [configs[k]])
    for name in (rundir.EPISODES, rundir.EVALUATIONS):
        rundir.split_csv(population_dir / name, dest / name, k, k + 1)
    test = rundir.read_test(population_dir)
    entry = dict(test["agents"][k], agent=0)
    rundir.write_json(dest / rundir.TEST, {"wall_s": test["wall_s"], "population_size": len(configs),
                                           "agents": [entry]})
    theta, sizes, _ = load_model(population_dir / rundir.MODEL)
    save_model(dest / rundir.MODEL, theta[k:k + 1].clone(), sizes, [configs[k]])
    learning_curve(dest / rundir.EPISODES, dest / rundir.CURVE)
    return {name: (dest / name).read_bytes() for name in RUN_FILES}


# ---------------------------------------------------------------------------------------------
# backends: each yields population results as they finish


def _local_worker_init() -> None:
    from lunar_dqn import runtime

    runtime.apply_threads()  # one torch thread per worker process (the library's choice)


Work = Callable[..., dict[str, Any]]  # work(task, progress=None) -> result; train_population by default


def _local_task(task: dict[str, Any], queue: Any, work: Work | None = None) -> dict[str, Any]:
    last = [0.0]

    def progress(update: dict[str, Any]) -> None:
        now = time.monotonic()
        if now - last[0] > 0.5:
            last[0] = now
            with contextlib.suppress(Exception):
                queue.put_nowait(update)

    return (work or train_population)(task, progress if queue is not None else None)


def run_local(tasks: list[dict[str, Any]], workers: int, on_progress: Callable[[dict[str, Any]], None] | None,
              work: Work | None = None) -> Iterator[dict[str, Any]]:
    """A process pool of ``workers`` processes (spawned, one torch thread each) running
    ``work(task, progress)`` (a module-level function; :func:`train_population` by default)."""
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = mp.get_context("spawn")
    manager = ctx.Manager() if on_progress is not None else None
    queue = manager.Queue() if manager is not None else None
    stop = threading.Event()

    def drain() -> None:
        while not stop.is_set():
            try:
                update = queue.get(timeout=0.2)
            except Exception:  # noqa: BLE001  (queue.Empty, or the manager shutting down)
                continue
            on_progress(update)

    drainer = threading.Thread(target=drain, daemon=True) if queue is not None else None
    if drainer is not None:
        drainer.start()
    pool = ProcessPoolExecutor(max_workers=max(1, min(workers, len(tasks))), mp_context=ctx,
                               initializer=_local_worker_init)
    try:
        pending = {pool.submit(_local_task, task, queue, work) for task in tasks}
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


def run_ray(tasks: list[dict[str, Any]], address: str | None, gpus_per_task: float,
            work: Work | None = None) -> Iterator[dict[str, Any]]:
    """Ray tasks with ``num_cpus=1`` (and ``num_gpus`` for CUDA runs) running ``work(task)``
    (:func:`train_population` by default), on the cluster at ``address`` or on a local Ray started
    here (and stopped at the end)."""
    ray = import_ray()
    started_here = not ray.is_initialized()
    if started_here:
        try:
            ray.init(address=address or None, include_dashboard=False, log_to_driver=False,
                     configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise LunarDQNError(f"cannot connect to Ray at {address or 'a new local Ray'}: "
                                f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    try:
        remote = ray.remote(num_cpus=1, num_gpus=gpus_per_task, max_retries=1)(work or train_population)
        refs = [remote.remote(task) for task in tasks]
        while refs:
            done, refs = ray.wait(refs, num_returns=1)
            yield ray.get(done[0])
    finally:
        for ref in locals().get("refs", []):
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


# ---------------------------------------------------------------------------------------------
# the runner


class _Bar:
    """The whole experiment's progress: runs done (fractional while populations train), env steps."""

    def __init__(self, total: int, done: int, steps: int, enabled: bool):
        self.display = ProgressDisplay(total, "run", enabled, decimals=1)
        self.enabled = enabled
        self.lock = threading.Lock()
        self.done = done
        self.steps = steps
        self.live: dict[int, tuple[float, int]] = {}   # population -> (runs-worth done, env steps)
        self.sizes: dict[int, int] = {}
        self._refresh()

    def progress(self, update: dict[str, Any]) -> None:
        with self.lock:
            pid = update["population"]
            fraction = update["done"] / max(update["total"], 1)
            self.live[pid] = (fraction * self.sizes.get(pid, 1), int(update["env_steps"]))
            self._refresh()

    def finished(self, pid: int, runs: int, steps: int) -> None:
        with self.lock:
            self.live.pop(pid, None)
            self.done += runs
            self.steps += steps
            self._refresh()

    def _refresh(self) -> None:
        live_runs = sum(v[0] for v in self.live.values())
        live_steps = sum(v[1] for v in self.live.values())
        self.display.update(min(self.done + live_runs, self.display.total),
                            {"env steps": self.steps + live_steps})

    def close(self) -> None:
        self.display.close()


def run_experiments(specs: list[Spec], out: str | Path, *, seeds: int | None = None,
                    overrides: dict[str, Any] | None = None, backend: str = "local", workers: int | None = None,
                    address: str | None = None, population_size: int = DEFAULT_POPULATION,
                    progress: bool = False) -> RunSummary:
    """Run every run of ``specs`` not yet complete in ``out``; resumable, one runner per ``out``.

    Args:
        specs: experiments (:func:`lunar_dqn.experiments.load_spec`).
        out: the experiment directory (created; may hold earlier experiments).
        seeds: repeats per variant instead of each spec's own.
        overrides: config values for every run (``--set``), e.g. a smaller budget.
        backend: ``local`` (a process pool) or ``ray``.
        workers: local processes (default: the machine's cores).
        address: a Ray cluster's address (default: start a local Ray).
        population_size: the most runs trained together as one population.
        progress: show a progress bar on stderr.
    """
    if backend not in BACKENDS:
        raise SpecError(f"--backend {backend!r} is invalid: expected one of {', '.join(BACKENDS)}")
    workers = (os.cpu_count() or 1) if workers is None else workers
    if workers < 1:
        raise SpecError(f"--workers {workers} is invalid: expected at least 1")
    if backend == "ray":
        import_ray()  # fail before anything is written
    out = Path(out)
    began = time.monotonic()
    summary = RunSummary(out)
    with _locked(out):
        the_plan = plan(specs, out, seeds, overrides, population_size, workers if backend == "local" else 1)
        record(out, the_plan.experiments)
        shutil.rmtree(out / TMP, ignore_errors=True)  # leftovers of a killed runner
        pending_ids = {r.id for pop in the_plan.populations for r in pop}
        summary.skipped = [r.id for r in the_plan.runs if r.id not in pending_ids]
        tasks = []
        for i, pop in enumerate(the_plan.populations):
            tasks.append({"population": i, "run_ids": [r.id for r in pop], "configs": [r.config.to_dict() for r in pop],
                          "workdir": str(out / TMP) if backend == "local" else None})
        done_steps = sum(_env_steps(out, rid) for rid in summary.skipped)
        bar = _Bar(len(the_plan.runs), len(summary.skipped), done_steps, progress and bool(tasks))
        for i, pop in enumerate(the_plan.populations):
            bar.sizes[i] = len(pop)
        try:
            if not tasks:
                results: Iterator[dict[str, Any]] = iter(())
            elif backend == "local":
                results = run_local(tasks, workers, bar.progress if bar.enabled else None)
            else:
                cuda = any(r.config.device == "cuda" for pop in the_plan.populations for r in pop)
                results = run_ray(tasks, address, 1 if cuda else 0)
            for result in results:
                if result["interrupted"]:
                    summary.interrupted = True
                    continue
                for run in result["runs"]:
                    file_run(out, run["id"], run["files"])
                    summary.trained.append(run["id"])
                bar.finished(result["population"], len(result["runs"]), sum(r["env_steps"] for r in result["runs"]))
        except KeyboardInterrupt:
            summary.interrupted = True
        finally:
            bar.close()
            shutil.rmtree(out / TMP, ignore_errors=True)
    summary.wall_s = time.monotonic() - began
    return summary


def _env_steps(out: Path, run_id: str) -> int:
    try:
        return int(rundir.read_test(out / RUNS / run_id)["agents"][0]["env_steps"])
    except (RunDirError, ValueError, KeyError, IndexError):
        return 0
