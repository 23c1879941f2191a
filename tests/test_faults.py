"""Real faults, not mocks: a full disk, a read-only folder, SIGKILL during a checkpoint write."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import one_error_line

import lunar_dqn
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint

pytestmark = pytest.mark.ci_required("faults")  # CI runs as root: these must not skip there


def _mount_tmpfs(where: Path, options: str) -> bool:
    where.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)], capture_output=True)
    return done.returncode == 0


@pytest.fixture
def tmpfs(tmp_path):
    """Mount points made by the test, unmounted afterwards; skips where mounting is not allowed."""
    mounted: list[Path] = []

    def mount(name: str, options: str) -> Path:
        where = tmp_path / name
        if not _mount_tmpfs(where, options):
            pytest.skip("cannot mount a tmpfs here (needs root in a sandbox that allows it)")
        mounted.append(where)
        return where

    yield mount
    for where in mounted:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def _cli(*args: str) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-m", "lunar_dqn.cli", *args, "--no-progress"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(ready, proc: subprocess.Popen, what: str, timeout: float = 120) -> None:
    """Poll until ``ready()``; fail at once, with the child's stderr, if the child ends first or
    the deadline passes (never return silently)."""
    deadline = time.monotonic() + timeout
    while not ready():
        if proc.poll() is not None:
            pytest.fail(f"the child ended (exit {proc.returncode}) before {what}: {proc.communicate()[1][-2000:]}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"no {what} within {timeout:.0f} s: {proc.communicate()[1][-2000:]}")
        time.sleep(0.05)


def _rows(run: Path) -> list[list[str]]:
    with (run / rundir.EPISODES).open() as handle:
        return [r[:-1] for r in list(csv.reader(handle))[1:]]


def test_a_full_disk_gives_one_line_and_the_run_resumes_once_space_is_back(tiny, tmpfs, tmp_path):
    config = tiny.replace(env_steps=2500, checkpoint_every=2)  # a checkpoint every 2 of some 10-25 episodes
    lunar_dqn.train(config, tmp_path / "full")
    (tmp_path / "c.yaml").write_text(json.dumps(config.to_dict()))
    disk = tmpfs("disk", "size=4m")
    run = disk / "run"
    proc = _cli("train", "--config", str(tmp_path / "c.yaml"), "--out", str(run))
    _wait_for((run / rundir.CHECKPOINT).exists, proc, "checkpoint")
    filler = disk / "filler"
    subprocess.run(["dd", "if=/dev/zero", f"of={filler}", "bs=64k"], capture_output=True)  # until ENOSPC
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, err
    line = one_error_line(err)
    assert "No space left" in line and "resume" in line, err
    assert "Traceback" not in out
    load_checkpoint(run / rundir.CHECKPOINT)  # the last checkpoint is intact
    filler.unlink()
    done = _cli("resume", str(run))
    _, err = done.communicate(timeout=300)
    assert done.returncode == 0, err
    assert _rows(run) == _rows(tmp_path / "full")


def test_a_read_only_output_folder_is_refused_in_one_line(tmpfs):
    folder = tmpfs("ro", "ro,size=1m")
    proc = _cli("train", "--out", str(folder / "run"), "--set", "env_steps=100")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and "cannot write" in one_error_line(err), err
    assert "Traceback" not in out


WRITER = """
import os, signal, sys, torch
from pathlib import Path
from lunar_dqn.io.checkpoint import save_checkpoint
path = Path(sys.argv[1])
save_checkpoint(path, {"x": torch.full((2_000_000,), 0.0)}, {"i": 0})
def fsync(fd):  # checkpoint 1's 8 MB are written, not yet synced or renamed: say so, wait for the kill
    print("writing", flush=True)
    signal.pause()
os.fsync = fsync
save_checkpoint(path, {"x": torch.full((2_000_000,), 1.0)}, {"i": 1})
"""


def _assert_checkpoint_0(path: Path, moment: str) -> None:
    tensors, state = load_checkpoint(path)
    assert state["i"] == 0 and float(tensors["x"][0]) == float(tensors["x"][-1]) == 0.0, moment


def test_sigkill_during_a_checkpoint_write_leaves_the_previous_one_loadable(tmp_path):
    # The writer stops inside checkpoint 1's write, after its data went to the temporary file and
    # before the sync and the rename, and is killed there: a cut at a known point, no race. Until the
    # rename, the checkpoint file must still be checkpoint 0, whole (an in-place write would show
    # checkpoint 1 there, or half of it), before and after the kill.
    path = tmp_path / "checkpoint" / "state.safetensors"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().startswith("writing"), "the writer died"
        assert list(path.parent.glob(f".{path.name}.*.tmp")), "no temporary file: the write is not mid-way"
        _assert_checkpoint_0(path, "mid-write")
        proc.kill()
        proc.wait()
        _assert_checkpoint_0(path, "after the kill")
    finally:
        proc.kill()
        proc.wait()


def _interrupted_run(config, run: Path) -> Path:
    """A run stopped by a real SIGINT at its first progress report: a checkpoint, no test yet."""
    def interrupt(progress):
        os.kill(os.getpid(), signal.SIGINT)

    assert lunar_dqn.train(config, run, progress=interrupt).interrupted
    return run


@pytest.mark.parametrize(("key", "value", "tensor"), [("hidden_sizes", [64, 64], "theta"),
                                                    ("memory_size", 777, "memory_obs")])
def test_a_checkpoint_of_another_architecture_is_refused(tiny, tmp_path, key, value, tensor):
    """config.yaml edited after the checkpoint: the network's or the memory's shape no longer fits."""
    import yaml

    from lunar_dqn.errors import RunDirError

    run = _interrupted_run(tiny, tmp_path / "run")
    data = yaml.safe_load((run / rundir.CONFIG).read_text())
    data["agents"][0][key] = value
    (run / rundir.CONFIG).write_text(yaml.safe_dump(data))
    with pytest.raises(RunDirError, match=rf"{tensor} has shape .* describes"):
        lunar_dqn.resume(run)


HOLDER = """
import sys, time
from pathlib import Path
from lunar_dqn.io.rundir import RunLock
lock = RunLock(Path(sys.argv[1]))
print("held", flush=True)
time.sleep(60)
"""


def test_a_busy_directory_names_its_holder_and_a_dead_holders_lock_is_taken_over(tmp_path):
    from lunar_dqn.errors import RunDirError
    from lunar_dqn.io.rundir import RunLock, locked

    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    with pytest.raises(RunDirError, match=f"in use by process {holder.pid}"):
        RunLock(tmp_path)
    with pytest.raises(RunDirError, match=f"in use by process {holder.pid}"):
        with locked(tmp_path):  # the experiment runner's and the tuner's lock is the same
            pass
    holder.kill()
    holder.wait()
    RunLock(tmp_path).release()  # the dead process's lock is gone with it


def test_a_finished_runs_lock_file_goes_and_a_lock_on_a_removed_file_is_taken_again(tmp_path, monkeypatch):
    from lunar_dqn.errors import RunDirError
    from lunar_dqn.io.rundir import LOCK, RunLock

    first = RunLock(tmp_path)
    stale = (tmp_path / LOCK).open("a+")  # a second process opened the file, not yet locked it
    first.release(remove=True)
    assert not (tmp_path / LOCK).exists()
    # that process now locks the removed file: it must see so and lock the file at the path instead
    real_open = Path.open
    opened = []

    def open_stale_first(self, *args, **kwargs):
        if self.name == LOCK and not opened:
            opened.append(self)
            return stale
        return real_open(self, *args, **kwargs)

    monkeypatch.setattr(Path, "open", open_stale_first)
    second = RunLock(tmp_path)
    assert opened and os.fstat(second.handle.fileno()).st_ino == os.stat(tmp_path / LOCK).st_ino
    monkeypatch.undo()
    with pytest.raises(RunDirError, match="in use by process"):  # the file at the path is the one held
        RunLock(tmp_path)
    second.release()
    assert (tmp_path / LOCK).exists()  # release() without remove keeps it (an interrupted run)


def test_a_crafted_checkpoint_runs_nothing(tiny, tmp_path):
    """A checkpoint replaced by a pickle whose loading would create a marker: resume refuses it."""
    import pickle

    from lunar_dqn.errors import ModelFileError

    class Payload:
        def __reduce__(self):
            return (open, (str(tmp_path / "marker"), "w"))

    run = _interrupted_run(tiny, tmp_path / "run")
    (run / rundir.CHECKPOINT).write_bytes(pickle.dumps(Payload()))
    with pytest.raises(ModelFileError, match="not a safetensors file"):
        lunar_dqn.resume(run)
    assert not (tmp_path / "marker").exists()


class _HalfWriter:
    """A file that writes half of what it is given, then fails as a full disk would."""

    def __init__(self, handle):
        self.handle = handle

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.handle.close()

    def write(self, data):
        self.handle.write(data[:len(data) // 2])
        self.handle.flush()
        raise OSError(28, "No space left on device")

    def __getattr__(self, name):
        return getattr(self.handle, name)


def _writers(tiny):
    """Every file another process or tool reads, each written once as "old" and once as "new"."""
    import torch

    from lunar_dqn.io.checkpoint import save_checkpoint, save_model

    configs = [tiny, tiny.replace(seed=1)]
    return {
        rundir.TEST: lambda p, v: rundir.write_json(p, {"agents": [{"mean": v}]}),
        rundir.MODEL: lambda p, v: save_model(p, torch.full((1, 8 * 4 + 4), float(v)), (8, 4), configs[:1]),
        rundir.CHECKPOINT: lambda p, v: save_checkpoint(p, {"theta": torch.full((3, 5), float(v))}, {"v": v}),
        rundir.CONFIG: lambda p, v: rundir.save_configs(p.parent, configs[v % 2:]),
    }


@pytest.mark.parametrize("name", [rundir.TEST, rundir.MODEL, rundir.CHECKPOINT, rundir.CONFIG])
def test_a_write_that_fails_midway_leaves_the_old_file_whole_and_no_partial_file(tiny, tmpfs, name):
    disk = tmpfs("disk", "size=1m")  # a real full disk: the write's temporary file gets no data page
    path = disk / "run" / name
    write = _writers(tiny)[name]
    write(path, 1)
    old = path.read_bytes()
    filler = disk / "filler"
    subprocess.run(["dd", "if=/dev/zero", f"of={filler}", "bs=4k"], capture_output=True)  # until ENOSPC
    with pytest.raises(OSError, match="No space"):
        write(path, 2)
    assert path.read_bytes() == old
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]  # no temporary file left beside it
    filler.unlink()
    write(path, 2)
    assert path.read_bytes() != old  # the same writer does replace the file when the disk lets it


def test_a_run_whose_final_write_fails_leaves_no_partial_test_json(tiny, tmp_path, monkeypatch):
    # simulated, not real (the real full disk is the test above): test.json's write alone fails,
    # after the model file was written, as a disk that fills at that moment would make it
    real = rundir.write_atomic

    def failing(path, data):  # the model file writes, then test.json's write fails midway
        if path.name == rundir.TEST:
            monkeypatch.setattr(os, "fdopen", lambda fd, *a, **k: _HalfWriter(real_fdopen(fd, *a, **k)))
        return real(path, data)

    real_fdopen = os.fdopen
    monkeypatch.setattr(rundir, "write_atomic", failing)
    with pytest.raises(OSError, match="No space"):
        lunar_dqn.train(tiny.replace(env_steps=600), tmp_path / "run")
    monkeypatch.undo()
    run = tmp_path / "run"
    assert not (run / rundir.TEST).exists()
    assert not [p.name for p in run.iterdir() if p.name.endswith(".tmp")]
    assert lunar_dqn.load(run).num_agents == 1  # the model file written before it is whole
