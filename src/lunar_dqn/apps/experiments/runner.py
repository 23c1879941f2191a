"""Run experiments: group runs into populations, train them on a backend, file each run's results.

Layout of an experiment directory::

    DIR/experiment.yaml      every experiment run here: its spec, settings and run ids
    DIR/runs/<run-id>/       one completed run (config.yaml, episodes.csv, evaluations.csv,
                             test.json, model.safetensors, learning_curve.png)
    DIR/tmp/<job>/           a population's run directory while it trains (a rerun resumes it), removed
                             once its runs are filed

A run directory appears only complete (written under tmp/, then renamed), so a rerun after a
crash trains exactly the runs whose directory is missing, and a population that was training
resumes from its last checkpoint (:mod:`lunar_dqn.jobs`: the same runs give the same job).
Runs that share shapes (:data:`lunar_dqn.config.SHARED_FIELDS`) train together as one
population; since an agent's results depend only on its own config and seed, splitting a
population's files per agent gives the same files as training each run alone.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from lunar_dqn import jobs
from lunar_dqn.apps.experiments.specs import Run, Spec
from lunar_dqn.apps.specfile import DEFAULT_POPULATION, SpecError, what_changed
from lunar_dqn.apps.terminal import BATCH_ETA_AFTER, ProgressDisplay
from lunar_dqn.errors import LunarDQNError, RunDirError
from lunar_dqn.io import rundir
from lunar_dqn.jobs.split import split_run
from lunar_dqn.training.progress import Progress

MANIFEST = "experiment.yaml"
RUNS = "runs"
TMP = "tmp"
RUN_FILES = (rundir.CONFIG, rundir.EPISODES, rundir.EVALUATIONS, rundir.TEST, rundir.MODEL, rundir.CURVE)


@dataclass
class Expansion:
    """One experiment as it will run: its spec, the settings given and its runs."""

    spec: Spec
    runs: list[Run]
    seeds: int
    overrides: dict[str, Any]
    variant_seeds: dict[str, int] = field(default_factory=dict)  # label -> repeats, where not ``seeds``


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
    resumed: dict[str, int] = field(default_factory=dict)  # run id -> env steps of the checkpoint it resumed from
    interrupted: bool = False
    wall_s: float = 0.0


def plan(specs: list[Spec], out: str | Path | None = None, seeds: int | None = None,
         overrides: dict[str, Any] | None = None, population_size: int = DEFAULT_POPULATION,
         workers: int = 1, variant_seeds: dict[str, int] | None = None) -> Plan:
    """Expand ``specs`` and group the runs not yet complete in ``out`` (all runs without ``out``);
    ``variant_seeds`` (label -> repeats) needs a single spec, whose variants it names."""
    variant_seeds = dict(variant_seeds or {})
    if variant_seeds and len(specs) != 1:
        raise SpecError(f"--variant-seeds needs a single experiment ({len(specs)} given): name one, e.g. "
                        "reproduce --experiments learning_rate --variant-seeds 5e-4=5")
    expansions = [Expansion(spec, spec.expand(seeds, overrides, variant_seeds), spec.seeds if seeds is None else seeds,
                            dict(overrides or {}), variant_seeds) for spec in specs]
    unique: dict[str, Run] = {}
    for exp in expansions:
        for run in exp.runs:
            unique.setdefault(run.id, run)
    runs = list(unique.values())
    pending = [r for r in runs if out is None or not (Path(out) / RUNS / r.id / rundir.TEST).is_file()]
    return Plan(expansions, runs, jobs.group_by_shape(pending, lambda r: r.config, population_size, workers))


def read_manifest(out: Path) -> dict[str, Any]:
    """DIR/experiment.yaml: ``{"experiments": {name: entry}}`` (empty if none yet)."""
    path = out / MANIFEST
    if not path.is_file():
        return {"experiments": {}}
    return rundir.read_mapping(path, "experiments", f"{path} is not an experiment manifest; it may be corrupt. "
                               "Use a new --out")


def record(out: Path, expansions: list[Expansion]) -> None:
    """Add the experiments to DIR/experiment.yaml, refusing one recorded there with other runs,
    unless only ``--seeds`` or ``--variant-seeds`` changed (the same spec and ``--set``): more
    seeds extend the record (the recorded runs are all still there, and the new seeds' runs join
    them); fewer keep it whole (e.g. the paper's 2 seeds rerun on a folder where an experiment was
    given a third: its recorded runs stay in the report, and only the missing runs of the fewer
    seeds train)."""
    manifest = read_manifest(out)
    known = manifest["experiments"]
    for exp in expansions:
        entry: dict[str, Any] = {"title": exp.spec.title, "seeds": exp.seeds}
        if exp.variant_seeds:
            entry["variant_seeds"] = dict(exp.variant_seeds)
        entry.update({"set": exp.overrides, "spec": exp.spec.raw,
                      "runs": [{"id": r.id, "variant": r.variant, "seed": r.seed} for r in exp.runs]})
        old = known.get(exp.spec.name)
        ids, old_ids = [r["id"] for r in entry["runs"]], [r["id"] for r in (old or {}).get("runs", [])]
        same = (old is not None and (old.get("set") or {}) == (entry["set"] or {})
                and old.get("spec") == entry["spec"])
        extended = same and set(old_ids) < set(ids)  # only the seeds differ: more of them
        if same and set(ids) < set(old_ids):
            continue  # fewer seeds than recorded: the record stays whole
        if old is not None and old_ids != ids and not extended:
            raise RunDirError(
                f"{out} already holds experiment {exp.spec.name} with other runs ({len(old.get('runs', []))} "
                f"recorded, {len(entry['runs'])} now): its spec, --seeds or --set changed "
                f"({what_changed(old, entry)}). Use a new --out, or rerun with the same spec and options "
                "(more --seeds or --variant-seeds than recorded adds seeds)")
        known[exp.spec.name] = entry
    out.mkdir(parents=True, exist_ok=True)
    rundir.write_atomic(out / MANIFEST, yaml.safe_dump(manifest, sort_keys=False, allow_unicode=True).encode())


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


def train_population(job: jobs.Job, progress: Callable[[Progress], None] | None = None) -> dict[str, Any]:
    """Train (or resume) one population (``job.payload["run_ids"]``: each agent's run id) and split
    its run directory per agent (a :mod:`lunar_dqn.jobs` work function): ``{"job", "interrupted",
    "resumed_from", "runs": [{"id", "env_steps", "files": {name: bytes}}]}``."""
    with jobs.train_job(job, progress) as done:
        answer = {"job": job.index, "interrupted": done.result.interrupted, "resumed_from": done.result.resumed_from,
                  "runs": []}
        if done.result.interrupted:
            return answer
        split = Path(tempfile.mkdtemp(prefix="lunar-dqn-split."))
        try:
            for k, rid in enumerate(job.payload["run_ids"]):
                split_run(done.run_dir, k, k + 1, split / rid)
                files = {name: (split / rid / name).read_bytes() for name in RUN_FILES}
                answer["runs"].append({"id": rid, "env_steps": int(done.result.env_steps[k]), "files": files})
        finally:
            shutil.rmtree(split, ignore_errors=True)
        return answer


class _Bar(jobs.BatchTally):
    """The whole experiment's progress: runs done (fractional while populations train), env steps,
    and how many populations are in their final test (trained, so counted as done, but not ended)."""

    def __init__(self, total: int, done: int, steps: int, enabled: bool):
        self.display = ProgressDisplay(total, "run", enabled, decimals=1, eta_after=BATCH_ETA_AFTER)
        self.enabled = enabled

        def show(runs: float, env_steps: int, testing: int) -> None:
            postfix: dict[str, Any] = {"env steps": env_steps}
            if testing:
                postfix["testing"] = f"{testing} population{'s' if testing != 1 else ''}"
            self.display.update(min(runs, total), postfix)

        super().__init__(show, done, steps)
        self._show()

    def training(self, job: int, p: Progress) -> None:
        """A population's record; a compile's note is said once (every worker builds its step)."""
        if p.phase == "compile":
            if p.note:
                self.display.note(p.note)
            return
        super().training(job, p)

    def close(self) -> None:
        self.display.close()


def run_experiments(specs: list[Spec], out: str | Path, *, seeds: int | None = None,
                    overrides: dict[str, Any] | None = None, variant_seeds: dict[str, int] | None = None,
                    backend: str = "local", workers: int | None = None,
                    address: str | None = None, population_size: int = DEFAULT_POPULATION,
                    progress: bool = False) -> RunSummary:
    """Run every run of ``specs`` (:func:`lunar_dqn.apps.experiments.load_spec`) not yet complete in the
    experiment directory ``out`` (created; may hold earlier experiments); resumable, one runner per
    ``out``. ``seeds``: repeats per variant instead of each spec's own; ``variant_seeds``: repeats
    for the variants it names (label -> N; a single spec), instead of ``seeds``; ``overrides``: config values
    for every run (``--set``), e.g. a smaller budget; ``backend``: ``local`` (a process pool of
    ``workers``, default the machine's cores; with one worker, this process) or ``ray`` (the
    cluster at ``address``, default a local Ray); ``population_size``: the most runs trained
    together as one population; ``progress``: show a progress bar on stderr."""
    where = jobs.make_backend(backend, workers, address)  # its refusals before anything is written
    out = Path(out)
    began = time.monotonic()
    summary = RunSummary(out)
    plan(specs, None, seeds, overrides, population_size, 1, variant_seeds)  # its refusals before out/ is made
    existed = out.exists()
    with rundir.locked(out):
        the_plan = plan(specs, out, seeds, overrides, population_size, where.workers, variant_seeds)
        manifest_before = (out / MANIFEST).read_bytes() if (out / MANIFEST).is_file() else None
        record(out, the_plan.experiments)
        folder = out / TMP if where.shares_disk else None
        todo = [jobs.resumable_job(i, [r.config.to_dict() for r in pop], folder, {"run_ids": [r.id for r in pop]})
                for i, pop in enumerate(the_plan.populations)]
        pending_ids = {r.id for pop in the_plan.populations for r in pop}
        summary.skipped = [r.id for r in the_plan.runs if r.id not in pending_ids]
        done_steps = sum(run_env_steps(out, rid) for rid in summary.skipped)
        bar = _Bar(len(the_plan.runs), len(summary.skipped), done_steps, progress and bool(todo))
        bar.new_batch({i: len(pop) for i, pop in enumerate(the_plan.populations)})

        def file(job: jobs.Job, result: dict[str, Any]) -> None:
            ids = job.payload["run_ids"]
            summary.resumed.update({rid: steps for rid, steps in zip(ids, result["resumed_from"], strict=True)
                                    if steps})
            if result["interrupted"]:
                return
            for run in result["runs"]:
                file_run(out, run["id"], run["files"])
                summary.trained.append(run["id"])
            bar.finished(result["job"], sum(r["env_steps"] for r in result["runs"]))

        try:
            summary.interrupted = jobs.submit(todo, train_population, where, out / TMP, file,
                                              bar.training if bar.enabled else None)
        except KeyboardInterrupt:
            summary.interrupted = True
        except LunarDQNError:
            if not summary.trained and not any((out / TMP).glob("*/" + rundir.CHECKPOINT)):
                _undo_start(out, manifest_before, existed)  # a failed start (Ray unreachable, ...)
            raise
        finally:
            bar.close()
    summary.wall_s = time.monotonic() - began
    return summary


def _undo_start(out: Path, manifest_before: bytes | None, existed: bool) -> None:
    """Leave ``out`` as it was before a start that trained nothing: the manifest as it was (or
    none), no lock, no tmp/, and no folder if this run made it."""
    if manifest_before is not None:
        rundir.write_atomic(out / MANIFEST, manifest_before)
    rundir.remove_unstarted(out, [MANIFEST] if manifest_before is None else [], [TMP], existed)


def run_env_steps(out: Path, run_id: str) -> int:
    """The env steps a completed run trained (0 if it cannot be read)."""
    try:
        return int(rundir.read_test(out / RUNS / run_id)["agents"][0]["env_steps"])
    except (RunDirError, ValueError, KeyError, IndexError):
        return 0
