"""jobs.shares without spawning a worker: a sharded run (RUN/workers/<w>/, shards.json) whose shares
have all finished resumes straight to their merge, which is the one-process run; a shards.json
that is corrupt or does not cover config.yaml's agents is refused in one line, touching nothing.
tests/test_parallel.py runs the workers themselves (train, Ctrl-C, SIGKILL, resume)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch
from conftest import SHARE_BOUNDS, SHARE_CONFIG, csv_rows

from lunar_dqn.config import make_config
from lunar_dqn.errors import LunarDQNError, RunDirError
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_model
from lunar_dqn.jobs import shares
from lunar_dqn.jobs.backends import JobsFailed
from lunar_dqn.jobs.job import Job


def sharded(trained: dict[str, Path], run: Path) -> Path:
    """A sharded run as `train --workers 2` leaves it once both workers finished, before the merge."""
    run.mkdir()
    rundir.save_configs(run, rundir.load_configs(trained["whole"]))
    (run / shares.WORKERS).mkdir()
    (run / shares.SHARDS).write_text(json.dumps({"shards": SHARE_BOUNDS}))
    for w in range(len(SHARE_BOUNDS)):
        shutil.copytree(trained[f"share{w}"], run / shares.WORKERS / str(w))
    return run


def test_a_sharded_run_whose_shares_finished_resumes_to_the_one_process_run(trained_shares: dict[str, Path],
                                                                            tmp_path: Path):
    whole = trained_shares["whole"]
    run = sharded(trained_shares, tmp_path / "run")
    assert shares.is_sharded(run) and not shares.is_sharded(whole)
    seen = []
    result = shares.resume_sharded(run, seen.append)
    assert not shares.is_sharded(run) and not (run / shares.WORKERS).exists()
    for name, drop in ((rundir.EPISODES, 1), (rundir.EVALUATIONS, 2)):
        assert csv_rows(run / name, drop) == csv_rows(whole / name, drop), name
    test = rundir.read_test(run)
    assert test["agents"] == rundir.read_test(whole)["agents"]
    assert torch.equal(load_model(run / rundir.MODEL)[0], load_model(whole / rundir.MODEL)[0])
    assert not result.interrupted and result.run_dir == run
    assert result.configs == rundir.load_configs(whole)
    assert result.env_steps == [2000, 2000, 1999] == result.resumed_from
    assert result.episodes == [a["episodes"] for a in test["agents"]]
    assert [t["mean"] for t in result.tests] == [a["mean"] for a in test["agents"]]
    # one summed progress record: both finished shares, the whole budget done
    last = seen[-1]
    assert (last.total_units, last.done_units, last.agents) == (5999, 5999, 3)
    assert (last.unit, last.phase) == ("step", "test")
    assert last.episodes == sum(result.episodes) and last.env_steps == 5999


@pytest.mark.parametrize(("text", "why"), [
    ("not json", "is corrupt; train the run again"),
    (json.dumps({"shard": [[0, 1], [1, 3]]}), "is corrupt; train the run again"),
    (json.dumps({"shards": [[0, 1], ["x", 3]]}), "is corrupt; train the run again"),
    (json.dumps({"shards": 3}), "is corrupt; train the run again"),
    (json.dumps({"shards": []}), "does not cover the 3 agents of config.yaml; train the run again"),
    (json.dumps({"shards": [[0, 1]]}), "does not cover the 3 agents of config.yaml; train the run again"),
    (json.dumps({"shards": [[1, 3]]}), "does not cover the 3 agents of config.yaml; train the run again"),
    (json.dumps({"shards": [[0, 2], [1, 3]]}), "does not cover the 3 agents of config.yaml; train the run again"),
    (json.dumps({"shards": [[0, 1], [2, 3]]}), "does not cover the 3 agents of config.yaml; train the run again"),
    (json.dumps({"shards": [[0, 1], [1, 1], [1, 3]]}), "does not cover the 3 agents of config.yaml; train the run "
                                                       "again"),
])
def test_a_shards_file_that_is_corrupt_or_misses_agents_is_refused_in_one_line(trained_shares: dict[str, Path],
                                                                              tmp_path: Path, text: str, why: str):
    run = sharded(trained_shares, tmp_path / "run")
    (run / shares.SHARDS).write_text(text)
    before = sorted(str(p.relative_to(run)) for p in run.rglob("*"))
    with pytest.raises(RunDirError) as refused:
        shares.resume_sharded(run, None)
    assert str(refused.value) == f"{run / shares.SHARDS} {why}"
    assert sorted(str(p.relative_to(run)) for p in run.rglob("*") if p.name != rundir.LOCK) == \
        [p for p in before if not p.endswith(rundir.LOCK)]
    assert not (run / rundir.TEST).exists()


def test_a_share_trained_in_this_process_reports_its_agents(tmp_path: Path):
    configs = [make_config("default", overrides={**SHARE_CONFIG, "env_steps": 300, "seed": s}) for s in (4, 5)]
    heard = []
    out = shares.train_share(Job(1, [c.to_dict() for c in configs], str(tmp_path / "share")), heard.append)
    assert heard and heard[-1].agents == 2  # its progress goes to the caller
    test = rundir.read_test(tmp_path / "share")
    assert out == {"job": 1, "interrupted": False, "env_steps": [300, 300],
                   "episodes": [a["episodes"] for a in test["agents"]], "diverged": [False, False],
                   "notes": out["notes"], "resumed_from": [0, 0]}
    assert isinstance(out["notes"], list)


def _configs(n: int = 3) -> list:
    return [make_config("default", overrides={**SHARE_CONFIG, "seed": s}) for s in range(n)]


def test_a_start_writes_config_and_shards_then_a_failure_before_any_checkpoint_takes_them_back(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    run = tmp_path / "run"
    seen = {}

    def failing(jobs, work, backend, on_progress=None):  # the workers' backend: both fail at once
        seen["shards"] = json.loads((run / shares.SHARDS).read_text())
        seen["agents"] = len(rundir.load_configs(run))
        seen["jobs"] = [(job.index, len(job.configs), job.run_dir) for job in jobs]
        raise JobsFailed("worker 0 failed: boom", death=False)

    monkeypatch.setattr(shares, "run_jobs", failing)
    with pytest.raises(LunarDQNError, match="^worker 0 failed: boom$"):
        shares.train_sharded(_configs(), run, 2, None)
    assert seen == {"shards": {"shards": [[0, 2], [2, 3]]}, "agents": 3,
                    "jobs": [(0, 2, str(run / shares.WORKERS / "0")), (1, 1, str(run / shares.WORKERS / "1"))]}
    assert not (run / rundir.CONFIG).exists() and not (run / shares.WORKERS).exists()


@pytest.mark.parametrize("checkpointed", [False, True])
def test_a_worker_that_dies_names_what_resume_can_do(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                     checkpointed: bool):
    run = tmp_path / "run"

    def dying(jobs, work, backend, on_progress=None):
        if checkpointed:  # share 1 had checkpointed before worker 0 died
            (run / shares.WORKERS / "1" / rundir.CHECKPOINT).parent.mkdir(parents=True)
            (run / shares.WORKERS / "1" / rundir.CHECKPOINT).write_bytes(b"")
        raise JobsFailed("worker 0 was killed by SIGKILL", death=True)

    monkeypatch.setattr(shares, "run_jobs", dying)
    with pytest.raises(LunarDQNError) as failed:
        shares.train_sharded(_configs(), run, 2, None)
    hint = (f"`lunar-dqn resume {run}` continues from the last checkpoints" if checkpointed
            else "nothing was checkpointed yet, so train again")
    assert str(failed.value) == f"worker 0 was killed by SIGKILL; {hint}"
    assert (run / rundir.CONFIG).exists() == checkpointed and (run / shares.SHARDS).exists() == checkpointed


def test_an_interrupted_share_leaves_the_run_unmerged_with_each_agents_counts(tmp_path: Path,
                                                                          monkeypatch: pytest.MonkeyPatch):
    run = tmp_path / "run"

    def interrupted(jobs, work, backend, on_progress=None):  # worker 0 stopped by Ctrl-C; worker 1 never reported
        yield {"job": 0, "interrupted": True, "env_steps": [40, 40], "episodes": [2, 3], "diverged": [False, True],
               "notes": ["a note"], "resumed_from": [0, 0]}

    monkeypatch.setattr(shares, "run_jobs", interrupted)
    configs = _configs()
    result = shares.train_sharded(configs, run, 2, None)
    assert result.interrupted and result.tests == [None] * 3 and result.notes == ["a note"]
    assert (result.env_steps, result.episodes, result.diverged) == ([40, 40, 0], [2, 3, 0], [False, True, False])
    assert result.resumed_from == [0, 0, 0] and 0 <= result.wall_s < 60
    assert result.run_dir == run and result.configs == configs
    assert shares.is_sharded(run) and not (run / rundir.TEST).exists()


def test_every_share_reported_but_one_interrupted_is_not_merged(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    def one_interrupted(jobs, work, backend, on_progress=None):
        for job in jobs:
            k = len(job.configs)
            yield {"job": job.index, "interrupted": job.index == 1, "env_steps": [9] * k, "episodes": [1] * k,
                   "diverged": [False] * k, "notes": [], "resumed_from": [0] * k}

    monkeypatch.setattr(shares, "run_jobs", one_interrupted)
    result = shares.train_sharded(_configs(), tmp_path / "run", 2, None)
    assert result.interrupted and result.env_steps == [9, 9, 9] and shares.is_sharded(tmp_path / "run")


@pytest.mark.parametrize("guarded", [False, True])
def test_a_script_without_a_main_guard_gets_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, guarded: bool):
    import sys

    from lunar_dqn.jobs.backends import NO_GUARD

    monkeypatch.setattr(sys, "excepthook", sys.excepthook)  # one_line_if_uncaught installs a hook: put it back
    message = "worker 0 failed: boom" if guarded else NO_GUARD

    def reimported(jobs, work, backend, on_progress=None):
        raise JobsFailed(message, death=False)

    monkeypatch.setattr(shares, "run_jobs", reimported)
    with pytest.raises(LunarDQNError) as failed:
        shares.train_sharded(_configs(), tmp_path / "run", 2, None)
    assert str(failed.value) == message and getattr(failed.value, "one_line", False) is not guarded


def test_a_start_checks_the_env_before_writing_anything(tmp_path: Path):
    bad = [c.replace(env_kwargs={"gravity": 1.0}) for c in _configs(2)]
    with pytest.raises(LunarDQNError) as refused:
        shares.train_sharded(bad, tmp_path / "run", 2, None)
    assert str(refused.value) == ("env_kwargs {'gravity': 1.0} do not fit LunarLander-v3: gravity (current value: "
                                  "1.0) must be between -12 and 0")  # the probe's line, not a worker's
    assert not (tmp_path / "run").exists()


def test_a_start_whose_first_write_fails_reports_that_failure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    def full(run_dir, configs):
        raise LunarDQNError("no space left on the device")  # before config.yaml and workers/ exist

    monkeypatch.setattr(rundir, "save_configs", full)
    with pytest.raises(LunarDQNError, match="^no space left on the device$"):
        shares.train_sharded(_configs(2), tmp_path / "run", 2, None)
    assert not (tmp_path / "run" / shares.WORKERS).exists()


def test_a_workers_compile_note_reaches_the_caller_as_it_is(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    from lunar_dqn.training.progress import Progress

    note = Progress(phase="compile", note="building the compiled step")

    def compiling(jobs, work, backend, on_progress=None):
        on_progress(1, note)
        yield {"job": 0, "interrupted": True, "env_steps": [0, 0], "episodes": [0, 0], "diverged": [False] * 2,
               "notes": [], "resumed_from": [0, 0]}

    monkeypatch.setattr(shares, "run_jobs", compiling)
    seen = []
    shares.train_sharded(_configs(), tmp_path / "run", 2, seen.append)
    assert seen == [note]
