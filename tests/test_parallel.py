"""One population over several worker processes (``--workers``): the same run directory and the
same files, agent for agent, as one process; Ctrl-C then resume; bad input."""

from __future__ import annotations

import csv
import fcntl
import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from conftest import TINY, one_error_line, run_cli

import lunar_dqn
from lunar_dqn import jobs
from lunar_dqn.config import Config, make_config
from lunar_dqn.errors import ConfigError
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint
from lunar_dqn.jobs import shares

ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def lines(run: Path, name: str, drop: int) -> list[str]:
    """A CSV's rows (header included) with the last ``drop`` columns (wall times) removed."""
    with (run / name).open() as handle:
        return [",".join(row[:-drop]) for row in csv.reader(handle)]


def test_agents_to_workers():
    assert jobs.even_split(5, 2) == [(0, 3), (3, 5)]
    assert jobs.even_split(3, 3) == [(0, 1), (1, 2), (2, 3)]
    assert jobs.even_split(8, 3) == [(0, 3), (3, 6), (6, 8)]  # sizes differ by at most one, the larger first
    assert jobs.even_split(2, 3) == [(0, 1), (1, 2), (2, 2)]
    assert jobs.resolve_workers(8, 3) == 3  # never more workers than agents
    assert jobs.resolve_workers(None, 1) == 1
    assert jobs.resolve_workers(None, 64) == min(os.cpu_count() or 1, 64)
    with pytest.raises(ConfigError, match="--workers 0 is invalid"):
        jobs.resolve_workers(0, 3)


def test_a_backend_carries_its_checks_workers_and_disk():
    """One place says where jobs run: the local backend's workers (default every core) and shared
    disk, Ray's one counted worker and no shared disk; a bad name or worker count is refused."""
    local = jobs.make_backend("local", 3)
    assert (local.name, local.workers, local.shares_disk) == ("local", 3, True)
    assert jobs.make_backend().workers == jobs.default_workers() == (os.cpu_count() or 1)
    ray = jobs.RayBackend("nowhere:1")  # nothing connects until jobs run
    assert (ray.name, ray.workers, ray.shares_disk) == ("ray", 1, False)
    if importlib.util.find_spec("ray") is not None:  # the ray extra (CI installs it; make test does not)
        assert jobs.make_backend("ray", 5, "nowhere:1") == ray  # --workers does not count on Ray
    with pytest.raises(ConfigError, match="--backend 'dask' is invalid: expected one of local, ray"):
        jobs.make_backend("dask")
    with pytest.raises(ConfigError, match="--workers 0 is invalid"):
        jobs.make_backend("ray", 0)
    assert list(jobs.run_jobs([], lambda *_: {}, local)) == []  # nothing to do: no process started


def _pretend(job: jobs.Job, progress=None) -> dict:
    """A work function that trains nothing: job 1 is interrupted (a signal), the others finish."""
    Path(job.run_dir).mkdir(parents=True)
    return {"job": job.index, "interrupted": job.index == 1}


def test_submit_files_each_finished_job_and_keeps_an_interrupted_one(tmp_path: Path):
    """The one loop of experiments and tune: a kill's leftovers that no job continues go first, every
    result is handed to the caller, a finished job's run directory is removed and an interrupted
    one's stays to be resumed; the folder goes once it is empty."""
    folder = tmp_path / "tmp"
    (folder / "job-stale").mkdir(parents=True)
    todo = [jobs.resumable_job(i, [{"seed": i}], folder, {}) for i in range(3)]
    filed = []
    interrupted = jobs.submit(todo, _pretend, jobs.make_backend("local", 1), folder,
                              lambda job, result: filed.append((job.index, result["interrupted"])))
    assert interrupted and filed == [(0, False), (1, True)]  # inline, a signal ends the batch
    assert [p.name for p in folder.iterdir()] == [Path(todo[1].run_dir).name]
    todo = todo[2:]
    assert not jobs.submit(todo, _pretend, jobs.make_backend("local", 1), folder,
                           lambda job, result: filed.append((job.index, result["interrupted"])))
    assert filed == [(0, False), (1, True), (2, False)] and not folder.exists()


@pytest.fixture(scope="module")
def config() -> Config:
    return make_config("default", overrides=dict(TINY))


@pytest.fixture(scope="module")
def one_process(config: Config, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, lunar_dqn.TrainResult]:
    run = tmp_path_factory.mktemp("parallel") / "one"
    return run, lunar_dqn.train(config, run, seeds=3, workers=1)


def assert_same_run(run: Path, reference: Path) -> None:
    """Every agent's rows (in the same order), evaluations, weights and test as in ``reference``."""
    assert lines(run, rundir.EPISODES, 1) == lines(reference, rundir.EPISODES, 1)
    assert lines(run, rundir.EVALUATIONS, 2) == lines(reference, rundir.EVALUATIONS, 2)
    for k in range(3):
        assert torch.equal(lunar_dqn.load(run, agent=k).theta, lunar_dqn.load(reference, agent=k).theta), k
    test = json.loads((run / rundir.TEST).read_text())["agents"]
    assert test == json.loads((reference / rundir.TEST).read_text())["agents"]
    assert [a["agent"] for a in test] == [0, 1, 2] and [a["seed"] for a in test] == [0, 1, 2]


def test_two_workers_write_the_run_of_one_process(config: Config, one_process: tuple[Path, lunar_dqn.TrainResult],
                                                  tmp_path: Path):
    reference, alone = one_process
    seen = []
    result = lunar_dqn.train(config, tmp_path / "two", seeds=3, workers=2, progress=seen.append)
    run = tmp_path / "two"
    assert len(lines(run, rundir.EPISODES, 1)) > 10
    assert_same_run(run, reference)
    assert result.tests == alone.tests and result.env_steps == alone.env_steps == [2500] * 3
    assert result.episodes == alone.episodes and result.diverged == [False] * 3 and not result.interrupted
    for name in (rundir.CONFIG, rundir.EPISODES, rundir.EVALUATIONS, rundir.TEST, rundir.MODEL, rundir.CHECKPOINT,
                 rundir.CURVE):
        assert (run / name).is_file(), name
    assert not (run / shares.WORKERS).exists()
    assert rundir.load_configs(run) == rundir.load_configs(reference)
    tensors, state = load_checkpoint(run / rundir.CHECKPOINT)
    assert tensors["theta"].shape[0] == 3 and state["env_steps"] == [2500] * 3
    assert state["episodes_csv_bytes"] == (run / rundir.EPISODES).stat().st_size
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (events,) = run.glob("events.out.tfevents.*")
    tb = EventAccumulator(str(events))
    tb.Reload()
    tags = set(tb.Tags()["scalars"])
    assert {f"agent{k}/episodic_return" for k in range(3)} <= tags and "worker1/steps_per_second" in tags
    returns = [e.value for e in tb.Scalars("agent2/episodic_return")]
    rewards = [float(r[3]) for r in csv.reader((run / rundir.EPISODES).open()) if r[0] == "2"]
    assert returns == pytest.approx(rewards, rel=1e-5)
    # one summed progress: the whole budget, ending with the test of all agents
    assert seen and seen[-1].total_units == 3 * 2500 and seen[-1].phase == "test"
    assert seen[-1].test_done == seen[-1].test_total == 3 * config.test_episodes
    assert max(p.done_units for p in seen if p.phase == "train") <= 3 * 2500
    with pytest.raises(lunar_dqn.LunarDQNError, match="already complete"):
        lunar_dqn.resume(run)


def _start_split_run(config: Config, tmp_path: Path, name: str) -> tuple[subprocess.Popen, Path]:
    """`lunar-dqn train --seeds 3 --workers 2` of ``config`` in a subprocess, returned once worker 1
    (one agent) has logged 3 episodes and worker 0 (two agents) one: both workers are training,
    their signal handlers in place."""
    (tmp_path / "c.yaml").write_text(json.dumps(config.to_dict()))
    run = tmp_path / name
    proc = subprocess.Popen([sys.executable, "-m", "lunar_dqn.cli", "train", "--config", str(tmp_path / "c.yaml"),
                             "--seeds", "3", "--workers", "2", "--out", str(run), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    logs = [run / shares.WORKERS / str(w) / rundir.EPISODES for w in (0, 1)]
    deadline = time.monotonic() + 120
    # worker 1 logged 3 episodes and worker 0 one: both started (a worker that spawned later
    # has no lock yet, and one whose parent dies while it starts never trains)
    def lines(log: Path) -> int:
        return len(log.read_text().splitlines()) if log.exists() else 0

    while lines(logs[0]) < 2 or lines(logs[1]) < 4:  # a header and 1 episode, a header and 3
        ended = proc.poll() is not None
        if ended or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the workers logged no 1 and 3 episodes ({'the run ended first' if ended else 'in 120 s'}): "
                        f"{proc.communicate()[1][-2000:]}")
        time.sleep(0.05)
    return proc, run


def test_ctrl_c_then_resume_equals_an_uninterrupted_run(config: Config, one_process: tuple[Path, lunar_dqn.TrainResult],
                                                        tmp_path: Path):
    proc, run = _start_split_run(config, tmp_path, "cut")
    proc.send_signal(signal.SIGINT)  # to the parent only: it passes the signal on to its workers
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted: checkpoint saved" in out and "Traceback" not in err
    assert not (run / rundir.TEST).exists() and (run / shares.SHARDS).is_file()
    assert (run / shares.WORKERS / "1" / rundir.CHECKPOINT).is_file()
    done = subprocess.run([sys.executable, "-m", "lunar_dqn.cli", "resume", str(run), "--no-progress"],
                          capture_output=True, text=True, env=ENV, timeout=300)
    assert done.returncode == 0, done.stderr
    assert_same_run(run, one_process[0])
    assert not (run / shares.WORKERS).exists()


def test_bad_workers_is_one_line_and_writes_nothing(tmp_path: Path):
    proc = run_cli("train", "--seeds", "3", "--workers", "0", "--out", tmp_path / "run", "--no-progress")
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == ["lunar-dqn train: error: --workers 0 is invalid: expected at least 1 "
                                                "(1: one process)"]
    assert not (tmp_path / "run").exists()


def test_sigkill_of_the_parent_stops_its_workers_and_resume_equals_an_uninterrupted_run(
        config: Config, one_process: tuple[Path, lunar_dqn.TrainResult], tmp_path: Path):
    proc, run = _start_split_run(config, tmp_path, "killed")  # fails loudly if the run is not under way
    proc.kill()  # the workers notice that their parent is gone, checkpoint and stop
    proc.wait()
    deadline = time.monotonic() + 60
    for w in (0, 1):  # wait for the orphaned workers to exit (the kernel drops their locks)
        with (run / shares.WORKERS / str(w) / rundir.LOCK).open() as lock:
            while True:
                try:
                    fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    assert time.monotonic() < deadline, f"worker {w} still runs a minute after its parent died"
                    time.sleep(0.1)
    assert not (run / shares.WORKERS / "1" / rundir.TEST).exists(), "worker 1 finished before it stopped"
    done = subprocess.run([sys.executable, "-m", "lunar_dqn.cli", "resume", str(run), "--no-progress"],
                          capture_output=True, text=True, env=ENV, timeout=300)
    assert done.returncode == 0, done.stderr
    assert_same_run(run, one_process[0])


def test_a_worker_killed_is_one_line_and_resume_equals_an_uninterrupted_run(
        config: Config, one_process: tuple[Path, lunar_dqn.TrainResult], tmp_path: Path):
    proc, run = _start_split_run(config, tmp_path, "lost")
    # kill worker 1, whose share (1 agent of 3) steps fastest: worker 0 (2 agents) is then still training
    worker = int((run / shares.WORKERS / "1" / rundir.LOCK).read_text())  # the PID of worker 1
    assert worker != proc.pid
    os.kill(worker, signal.SIGKILL)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, err
    # worker 1 had not checkpointed yet (checkpoint_every=4 episodes, killed after 3), but worker 0
    # checkpoints as it stops: resume continues it and starts worker 1's share again
    # (the hint names the command as this process ran it: `<python> -m lunar_dqn.cli`)
    line = one_error_line(err)  # one error line; a library's warning may come beside it
    assert line.startswith("lunar-dqn train: error: worker 1 was killed by SIGKILL (out of memory?); `"), line
    assert line.endswith(f" -m lunar_dqn.cli resume {run}` continues from the last checkpoints"), line
    # worker 0 was told to stop DEAD_GRACE_S after worker 1 died: it checkpointed and stopped, or on a
    # fast machine finished its share first; either way nothing is merged until resume
    assert not (run / rundir.TEST).exists()
    done = subprocess.run([sys.executable, "-m", "lunar_dqn.cli", "resume", str(run), "--no-progress"],
                          capture_output=True, text=True, env=ENV, timeout=300)
    assert done.returncode == 0, done.stderr
    assert_same_run(run, one_process[0])


def test_split_and_merge_are_one_pair_of_inverses(one_process: tuple[Path, lunar_dqn.TrainResult], tmp_path: Path):
    """jobs.split: a finished run of 3 agents cut into shares (agents 0 and 1-2, each as it would
    be alone) and merged back gives the same logs, weights and test, byte for byte."""
    from lunar_dqn.jobs.split import merge_runs, split_run

    run, _ = one_process
    shares = [tmp_path / "a", tmp_path / "b"]
    split_run(run, 0, 1, shares[0])
    split_run(run, 1, 3, shares[1])
    assert [c.seed for c in rundir.load_configs(shares[1])] == [1, 2]
    assert [a["agent"] for a in rundir.read_test(shares[1])["agents"]] == [0, 1]
    assert torch.equal(lunar_dqn.load(shares[1], agent=0).theta, lunar_dqn.load(run, agent=1).theta)
    merged = tmp_path / "merged"
    merged.mkdir()
    sizes, test = merge_runs(merged, shares, [0, 1], rundir.load_configs(run))
    for name in (rundir.EPISODES, rundir.EVALUATIONS):  # a split or a merge writes "\n" line ends
        assert (merged / name).read_bytes() == (run / name).read_bytes().replace(b"\r\n", b"\n"), name
        assert sizes[name] == (merged / name).stat().st_size
    assert test["agents"] == rundir.read_test(run)["agents"]
    for k in range(3):
        assert torch.equal(lunar_dqn.load(merged / rundir.MODEL, agent=k).theta, lunar_dqn.load(run, agent=k).theta)


def test_two_workers_write_the_rows_of_one_process_where_a_budget_ends_mid_tick(config: Config, tmp_path: Path):
    """E = 4 envs and budgets of 1,000 and 998 env steps: agent 1's last tick steps 2 envs (to
    998) where agent 0's steps 4 (to 1,000), and with 10-step episodes both end episodes there;
    one process writes agent 0's rows of that tick first, and so must the merge of two workers."""
    base = config.replace(num_envs=4, env_kwargs={"max_episode_steps": 10}, eval_every=400, test_episodes=1)
    configs = [base.replace(env_steps=1000), base.replace(seed=1, env_steps=998)]
    lunar_dqn.train(configs, tmp_path / "one", workers=1, progress=None)
    lunar_dqn.train(configs, tmp_path / "two", workers=2, progress=None)
    for name, drop in ((rundir.EPISODES, 1), (rundir.EVALUATIONS, 2)):
        assert lines(tmp_path / "two", name, drop) == lines(tmp_path / "one", name, drop), name
    last = [row.split(",")[:3] for row in lines(tmp_path / "one", rundir.EPISODES, 1)[-6:]]
    assert [(a, s) for a, _, s in last] == [("0", "1000")] * 4 + [("1", "998")] * 2  # the case this is about


def test_configs_of_another_budget_kind_never_share_a_population():
    by_steps = make_config("default", overrides={"env_steps": 1000})
    by_episodes = make_config("default", overrides={"env_steps": None, "episodes": 10})
    other_seed = by_steps.replace(seed=7)
    assert jobs.shape_key(by_steps) == jobs.shape_key(other_seed)
    assert jobs.shape_key(by_steps) != jobs.shape_key(by_episodes)
    groups = jobs.group_by_shape([by_steps, by_episodes, other_seed], lambda c: c, max_size=8)
    assert sorted(len(g) for g in groups) == [1, 2]
