"""Experiments end to end on tiny specs: results per run, resume after SIGKILL, the report, Ray."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import yaml

import lunar_dqn
from lunar_dqn.apps.experiments import runner
from lunar_dqn.apps.experiments.report import write_report
from lunar_dqn.apps.experiments.runner import train_population as _train_population
from lunar_dqn.apps.experiments.specs import load_spec
from lunar_dqn.errors import RunDirError
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint

TINY = {"hidden_sizes": [16, 16], "episodes": 3, "memory_size": 500, "test_trials": 1, "test_episodes": 2,
        "eval_every": 0, "checkpoint_every": 0}


def write_spec(folder: Path, name: str = "tiny", **extra: object) -> Path:
    spec = {"name": name, "title": "A tiny experiment", "description": "for tests", "preset": "paper",
            "overrides": dict(TINY), "seeds": 2,
            "variants": [{"label": "replay", "set": {}},
                         {"label": "no replay", "set": {"memory_size": 32, "batch_size": 32, "learning_starts": 32}}],
            "axes": {"gamma": [0.9, 0.99]},
            "findings": [{"claim": "replay beats no replay", "better": ["replay, 0.99", "no replay, 0.99"]},
                         {"claim": "0.9 never solves", "never_solved": ["replay, 0.9"]}],
            "figures": [{"kind": "run_curve", "variant": "replay, 0.99", "paper_figure": "Fig 1"},
                        {"kind": "box", "paper_figure": "Fig 3", "extra": [{"experiment": "other", "variant": "x"}]},
                        {"kind": "mean_curves"}]}
    spec.update(extra)
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def rows(path: Path) -> list[list[str]]:
    """A CSV's rows without the wall-clock column."""
    with path.open(newline="") as handle:
        data = list(csv.reader(handle))
    drop = [i for i, name in enumerate(data[0]) if name.startswith("wall") or name == "eval_s"]
    return [[v for i, v in enumerate(row) if i not in drop] for row in data]


def snapshot(folder: Path) -> dict[str, tuple[int, bytes]]:
    files = [p for p in folder.rglob("*") if p.is_file()]
    return {str(p.relative_to(folder)): (p.stat().st_mtime_ns, p.read_bytes()) for p in files}


@pytest.fixture(scope="module")
def experiment(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, runner.RunSummary]:
    folder = tmp_path_factory.mktemp("tiny")
    spec = write_spec(folder)
    out = folder / "out"
    summary = runner.run_experiments([load_spec(spec)], out, workers=2, population_size=3)
    return spec, out, summary


def test_every_run_lands_in_its_own_directory(experiment: tuple[Path, Path, runner.RunSummary]):
    spec, out, summary = experiment
    runs = load_spec(spec).expand()
    assert len(runs) == 8 and sorted(summary.trained) == sorted(r.id for r in runs)
    assert sorted(p.name for p in (out / runner.RUNS).iterdir()) == sorted(r.id for r in runs)
    assert not (out / runner.TMP).exists()
    for run in runs:
        folder = out / runner.RUNS / run.id
        assert {p.name for p in folder.iterdir()} == set(runner.RUN_FILES)
        assert rundir.load_configs(folder) == [run.config]
        test = json.loads((folder / rundir.TEST).read_text())
        assert [a["agent"] for a in test["agents"]] == [0] and test["agents"][0]["seed"] == run.seed
        assert {r[0] for r in rows(folder / rundir.EPISODES)[1:]} == {"0"}
        policy = lunar_dqn.load(folder)
        assert policy.num_agents == 1 and policy.config == run.config


def _assert_split_equals_alone(folder: Path, config: lunar_dqn.Config, tmp: Path) -> None:
    alone = lunar_dqn.train([config], tmp)
    assert rows(folder / rundir.EPISODES) == rows(tmp / rundir.EPISODES)
    assert json.loads((folder / rundir.TEST).read_text())["agents"][0]["rewards"] == alone.tests[0]["rewards"]
    split, single = lunar_dqn.load(folder), lunar_dqn.load(tmp)
    assert split.configs == single.configs
    # bit for bit: each agent's rows of the batched matmuls and its Adam row are computed on
    # their own on the CPU, so neither K nor the neighbours change a single rounding
    assert torch.equal(split.theta, single.theta)


def test_every_run_split_from_its_population_equals_the_run_alone(experiment, tmp_path: Path):
    # the paper preset, populations of 3 (the runner groups the 8 runs by shape: 3 + 1 with replay)
    spec, out, _ = experiment
    for i, run in enumerate(load_spec(spec).expand()):
        _assert_split_equals_alone(out / runner.RUNS / run.id, run.config, tmp_path / f"alone{i}")


def test_default_preset_runs_split_from_a_population_equal_the_run_alone(tmp_path: Path):
    # the default preset's learner (target network, double DQN, Huber, clipping), populations of 4
    spec = write_spec(tmp_path, "tiny_default", preset="default",
                      overrides={**TINY, "learning_starts": 64, "target_update": 50, "episodes": 4,
                                 "stop_when_solved": False})  # no evaluations to stop at
    out = tmp_path / "out"
    runner.run_experiments([load_spec(spec)], out, workers=1, population_size=4)
    for i, run in enumerate(load_spec(spec).expand()):
        _assert_split_equals_alone(out / runner.RUNS / run.id, run.config, tmp_path / f"alone{i}")


def test_rerun_skips_completed_runs_and_a_changed_spec_is_refused(experiment, tmp_path: Path):
    spec, out, _ = experiment
    before = snapshot(out / runner.RUNS)
    again = runner.run_experiments([load_spec(spec)], out, workers=1)
    assert again.trained == [] and len(again.skipped) == 8
    assert snapshot(out / runner.RUNS) == before
    manifest = (out / runner.MANIFEST).read_bytes()
    fewer = runner.run_experiments([load_spec(spec)], out, seeds=1, workers=1)  # the record stays whole
    assert fewer.trained == [] and len(fewer.skipped) == 4
    assert (out / runner.MANIFEST).read_bytes() == manifest and snapshot(out / runner.RUNS) == before
    with pytest.raises(RunDirError, match="already holds experiment tiny with other runs"):
        runner.run_experiments([load_spec(spec)], out, seeds=1, overrides={"epsilon_min": 0.05})  # fewer and --set
    changed = write_spec(tmp_path, axes={"gamma": [0.9, 0.95]}, findings=[], figures=None)
    with pytest.raises(RunDirError, match="spec, --seeds or --set changed"):
        runner.run_experiments([load_spec(changed)], out)


def test_more_seeds_extend_a_recorded_experiment_and_train_only_the_new_seeds(tmp_path: Path):
    spec = write_spec(tmp_path, "grow", variants=[{"label": "replay", "set": {}}], axes=None, findings=[],
                      figures=None, seeds=1, overrides={**TINY, "episodes": 3})
    out = tmp_path / "out"
    first = runner.run_experiments([load_spec(spec)], out, workers=1)
    before = snapshot(out / runner.RUNS)
    grown = runner.run_experiments([load_spec(spec)], out, workers=1, seeds=2)
    assert grown.skipped == first.trained and len(grown.trained) == 1
    assert {k: v for k, v in snapshot(out / runner.RUNS).items() if k in before} == before  # untouched
    entry = runner.read_manifest(out)["experiments"]["grow"]
    assert entry["seeds"] == 2 and [r["seed"] for r in entry["runs"]] == [0, 1]
    with pytest.raises(RunDirError, match=r"--set episodes: unset → 4"):  # more seeds, but another --set
        runner.run_experiments([load_spec(spec)], out, seeds=3, overrides={"episodes": 4})


def test_variant_seeds_extend_one_variant_and_a_plain_rerun_keeps_the_record(tmp_path: Path):
    spec = write_spec(tmp_path, "uneven", variants=[{"label": "replay", "set": {}}], findings=[], figures=None,
                      seeds=1, overrides={**TINY, "episodes": 2})
    out = tmp_path / "out"
    first = runner.run_experiments([load_spec(spec)], out, workers=1)
    grown = runner.run_experiments([load_spec(spec)], out, workers=1, variant_seeds={"replay, 0.9": 3})
    assert grown.skipped == first.trained and len(grown.trained) == 2
    entry = runner.read_manifest(out)["experiments"]["uneven"]
    assert entry["seeds"] == 1 and entry["variant_seeds"] == {"replay, 0.9": 3}
    assert [(r["variant"], r["seed"]) for r in entry["runs"]] == [("replay, 0.9", 0), ("replay, 0.9", 1),
                                                                   ("replay, 0.9", 2), ("replay, 0.99", 0)]
    again = runner.run_experiments([load_spec(spec)], out, workers=1)  # without them: nothing lost, nothing trained
    assert again.trained == [] and runner.read_manifest(out)["experiments"]["uneven"] == entry
    write_report(out)
    assert "| replay, 0.9 | 3/3 |" in (out / "report.md").read_text()
    with pytest.raises(RunDirError, match=r"--variant-seeds replay, 0.9=3 → replay, 0.99=2"):
        runner.run_experiments([load_spec(spec)], out, variant_seeds={"replay, 0.99": 2})


def test_runs_kept_as_their_small_files_only_count_as_finished_and_report_the_same(experiment, tmp_path: Path):
    """What docs/reproduction/ commits of a run (config.yaml, episodes.csv, evaluations.csv,
    test.json; not the model or the curve): a rerun on that folder trains none of them again, and
    the report from them has the same tables and verdicts."""
    spec, out, _ = experiment
    kept = tmp_path / "kept"
    shutil.copytree(out, kept, ignore=shutil.ignore_patterns("tmp", "report*", "figures", rundir.MODEL, rundir.CURVE))
    assert not list(kept.rglob(rundir.MODEL)) and len(list(kept.rglob(rundir.TEST))) == 8
    again = runner.run_experiments([load_spec(spec)], kept, workers=1)
    assert again.trained == [] and len(again.skipped) == 8
    write_report(out)
    write_report(kept)
    body = lambda folder: (folder / "report.md").read_text().split("\n", 3)[3]  # noqa: E731 (its folder and date aside)
    assert body(kept) == body(out)


def test_report_has_tables_verdicts_and_every_figure(experiment):
    _, out, _ = experiment
    written = write_report(out)
    md = (out / "report.md").read_text()
    assert len(written["figures"]) == 3 and all(p.is_file() and p.stat().st_size > 5000 for p in written["figures"])
    for path in written["figures"]:
        assert f"]({path.relative_to(out).as_posix()})" in md
    assert "| replay, 0.99 | 2/2 |" in md and "test IQM [95% CI]" in md
    assert "Winner: **" in md and "replay beats no replay: **" in md
    # two seeds per variant: too few for a claim (MIN_SEEDS_CLAIM), and the report says so
    assert "0.9 never solves: **cannot tell** (a verdict needs at least 3 seeds per variant" in md
    assert "8 runs completed: 4 variants × 2 seeds." in md
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 3 and "src=\"figures/" not in page


@pytest.mark.ci_required("chromium")  # .ci/run installs Chromium: this must not skip there
def test_report_opens_in_headless_chromium(experiment):
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("Chromium is not installed (CI installs it with `apt-get install -y chromium`)")
    _, out, _ = experiment
    write_report(out)
    result = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=10000",
                             "--dump-dom", (out / "report.html").as_uri()], capture_output=True, text=True,
                            timeout=120)
    assert 'data-figures-loaded="3/3"' in result.stdout, result.stderr[-2000:]


def test_resume_after_sigkill_completes_every_run_once(tmp_path: Path):
    spec = write_spec(tmp_path, name="killed", variants=[{"label": "base", "set": {}}], findings=[], figures=None,
                      axes={"gamma": [0.9, 0.95, 0.99]})
    out = tmp_path / "out"
    code = ("import sys; from lunar_dqn.apps.experiments import load_spec, runner; "
            "runner.run_experiments([load_spec(sys.argv[1])], sys.argv[2], workers=1, population_size=1)")
    proc = subprocess.Popen([sys.executable, "-c", code, str(spec), str(out)], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not ((out / runner.RUNS).is_dir() and any((out / runner.RUNS).iterdir())):  # a first run finished
        ended = proc.poll() is not None
        if ended or time.monotonic() > deadline:
            with contextlib.suppress(ProcessLookupError):  # its workers too, if any is left
                os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail(f"no run finished {'before the runner ended' if ended else 'in 120 s'}: "
                        f"{proc.communicate()[1].decode()[-2000:]}")
        time.sleep(0.05)
    assert proc.poll() is None, "the runner finished before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)   # the runner and its workers, as an OOM kill or a lost node would
    proc.wait()
    done = sorted(p.name for p in (out / runner.RUNS).iterdir())
    assert 1 <= len(done) < 6
    before = {name: snapshot(out / runner.RUNS / name) for name in done}
    summary = runner.run_experiments([load_spec(spec)], out, workers=1, population_size=1)
    ids = [r.id for r in load_spec(spec).expand()]
    assert sorted(summary.skipped) == done and sorted(summary.trained + summary.skipped) == sorted(ids)
    assert sorted(p.name for p in (out / runner.RUNS).iterdir()) == sorted(ids)
    assert {name: snapshot(out / runner.RUNS / name) for name in done} == before
    assert not (out / runner.TMP).exists()


def _kill_at_first_checkpoint(code: str, args: list[str], out: Path) -> Path:
    """Start ``python -c code args`` in a session of its own, wait until a population in training
    under ``out/tmp/`` has checkpointed, SIGKILL the runner alone, wait for its workers to let go
    of the population, and return its run directory."""
    proc = subprocess.Popen([sys.executable, "-c", code, *args], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not (found := sorted((out / runner.TMP).glob(f"job-*/{rundir.CHECKPOINT}"))):
        if proc.poll() is not None or time.monotonic() > deadline:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail(f"no population checkpointed: {proc.communicate()[1].decode()[-2000:]}")
        time.sleep(0.02)
    assert proc.poll() is None, "the runner finished before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)  # the runner alone: its workers see it gone, checkpoint and stop
    proc.wait()
    run = found[0].parent.parent  # out/tmp/job-*
    deadline = time.monotonic() + 60
    while True:  # until no process holds the population's lock (orphaned workers finish checkpointing)
        try:
            rundir.RunLock(run).release()
            break
        except RunDirError:
            assert time.monotonic() < deadline, "an orphaned worker kept the population's lock"
            time.sleep(0.1)
    return run


def _assert_same_runs(a: Path, b: Path, ids: list[str]) -> None:
    for rid in ids:
        mine, theirs = a / runner.RUNS / rid, b / runner.RUNS / rid
        for name in (rundir.EPISODES, rundir.EVALUATIONS):
            assert rows(mine / name) == rows(theirs / name), (rid, name)
        assert [{k: v for k, v in e.items() if k != "tested_weights"} for e in rundir.read_test(mine)["agents"]] == \
            [{k: v for k, v in e.items() if k != "tested_weights"} for e in rundir.read_test(theirs)["agents"]]
        assert torch.equal(lunar_dqn.load(mine).theta, lunar_dqn.load(theirs).theta)


def test_an_experiment_killed_mid_population_resumes_it_from_its_checkpoint(tmp_path: Path):
    # issue 19: a rerun continues the populations a kill interrupted, from their last checkpoint.
    # Two worker processes, and only the runner is killed: its workers see it gone, checkpoint
    # and stop (in one process, a kill takes the training with it: the same resume follows).
    workers = 2
    spec = write_spec(tmp_path, name="cut", variants=[{"label": "base", "set": {}}], findings=[], figures=None,
                      axes={"gamma": [0.99]}, seeds=2,
                      overrides={**TINY, "episodes": 10, "checkpoint_every": 2, "eval_every": 500, "eval_episodes": 2})
    code = ("import sys; from lunar_dqn.apps.experiments import load_spec, runner; runner.run_experiments("
            "[load_spec(sys.argv[1])], sys.argv[2], workers=int(sys.argv[3]), population_size=1)")
    out = tmp_path / "out"
    run = _kill_at_first_checkpoint(code, [str(spec), str(out), str(workers)], out)
    _, state = load_checkpoint(run / rundir.CHECKPOINT)
    assert 0 < sum(state["env_steps"]) and not (run / rundir.TEST).exists()
    configs = rundir.load_configs(run)
    summary = runner.run_experiments([load_spec(spec)], out, workers=workers, population_size=1)
    ids = [r.id for r in load_spec(spec).expand()]
    by_config = {json.dumps(r.config.to_dict(), sort_keys=True): r.id for r in load_spec(spec).expand()}
    resumed = [by_config[json.dumps(c.to_dict(), sort_keys=True)] for c in configs]
    # the population went on from the checkpoint it had (no env step before it was trained again)
    assert {rid: summary.resumed[rid] for rid in resumed} == dict(zip(resumed, state["env_steps"], strict=True))
    assert sorted(summary.trained + summary.skipped) == sorted(ids) and not (out / runner.TMP).exists()
    whole = tmp_path / "whole"
    runner.run_experiments([load_spec(spec)], whole, workers=1, population_size=1)
    _assert_same_runs(out, whole, ids)


KILL_MARKERS = "LUNAR_DQN_TEST_KILL_MARKERS"  # a folder: a task that finds no marker of its job kills itself


def _dies_once_mid_population(job, progress=None):
    """The experiment runner's work function, but a job's first attempt SIGKILLs its own worker
    process 50 env steps into the population's training (as an OOM kill or a lost node would)."""
    from lunar_dqn.training.trainer import Trainer

    marker = Path(os.environ[KILL_MARKERS]) / f"job{job.index}"
    if not marker.exists():
        marker.write_text(str(os.getpid()))
        original = Trainer._tick

        def tick(self):
            original(self)
            if self.state.env_steps.max() >= 50:
                os.kill(os.getpid(), signal.SIGKILL)

        Trainer._tick = tick  # in this worker process only, which dies with it
    return _train_population(job, progress)


@pytest.mark.ci_required("ray")  # .ci/run installs the ray extra: there a skip fails the run
def test_on_ray_a_task_killed_mid_population_is_retried_and_the_runs_equal_the_local_backends(experiment,
                                                                                          tmp_path: Path,
                                                                                          monkeypatch):
    """An experiment on a local Ray whose every task's first attempt dies mid-population (SIGKILL
    of its worker process): Ray retries each, and every run's files equal the local backend's."""
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'lunar-dqn[ray]')")
    spec, out, _ = experiment
    small = write_spec(tmp_path, name="tiny", axes={"gamma": [0.99]}, seeds=1, findings=[],
                       figures=[{"kind": "box"}])
    markers = tmp_path / "markers"
    markers.mkdir()
    monkeypatch.setenv(KILL_MARKERS, str(markers))  # Ray's workers inherit the environment, and import
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv("RAY_worker_niceness", "0")  # Ray's default 15 starves its workers beside busy cores
    monkeypatch.setattr(runner, "train_population", _dies_once_mid_population)  # this module to take its function
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, _node_ip_address="127.0.0.1")
    try:
        summary = runner.run_experiments([load_spec(small)], tmp_path / "ray", backend="ray")
    finally:
        ray.shutdown()
    assert sorted(p.name for p in markers.iterdir()) == ["job0", "job1"]  # every first attempt died ...
    assert len(summary.trained) == 2 and not summary.interrupted  # ... and its retry trained it to the end
    for rid in summary.trained:
        mine, local = tmp_path / "ray" / runner.RUNS / rid, out / runner.RUNS / rid
        assert rows(mine / rundir.EPISODES) == rows(local / rundir.EPISODES)
        assert rows(mine / rundir.EVALUATIONS) == rows(local / rundir.EVALUATIONS)
        assert rundir.read_test(mine)["agents"] == rundir.read_test(local)["agents"]
        # not the file's bytes: safetensors orders its metadata keys differently from process to process
        assert torch.equal(lunar_dqn.load(mine).theta, lunar_dqn.load(local).theta)


def test_a_paper_experiments_report_says_where_its_test_differs_from_the_papers(experiment, tmp_path: Path):
    _, out, _ = experiment
    paper = tmp_path / "paper"
    shutil.copytree(out, paper, ignore=shutil.ignore_patterns("tmp", "report*", "figures"))
    manifest = yaml.safe_load((paper / runner.MANIFEST).read_text())
    for entry in manifest["experiments"].values():
        entry["spec"]["paper"] = True
    (paper / runner.MANIFEST).write_text(yaml.safe_dump(manifest, sort_keys=False, allow_unicode=True))
    write_report(paper)
    md = (paper / "report.md").read_text()
    # the tiny runs test 1 x 2 episodes: the report names both differences, and what is the same
    assert "Against the paper's own test (its published code): the same ε, tested weights, time limit; " \
           "but trials 1 (the paper: 10); episodes a trial 2 (the paper: 100)" in md
    assert "which no longer runs) with fixed reset seeds" in md
    write_report(out)
    assert "Against the paper's own test" not in (out / "report.md").read_text()  # not a paper experiment
