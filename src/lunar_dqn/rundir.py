"""The run directory: its file names, atomic writes, and the CSV logs that resume can rewind.

Files others read (config, results, model, checkpoint) are written beside their final name and
renamed into place, so a crash leaves the old version or the new one, never half of one.
"""

from __future__ import annotations

import csv
import json
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from lunar_dqn import __version__
from lunar_dqn.config import Config, check_population
from lunar_dqn.errors import ConfigError, RunDirError

CONFIG = "config.yaml"
EPISODES = "episodes.csv"
EVALUATIONS = "evaluations.csv"
TEST = "test.json"
MODEL = "model.safetensors"
CHECKPOINT = "checkpoint/state.safetensors"
CURVE = "learning_curve.png"
VIDEOS = "videos"

EPISODE_COLUMNS = ("agent", "episode", "env_steps", "reward", "length", "epsilon", "loss", "wall_s")
# wall_s: seconds since the run started; eval_s: of those, seconds spent in evaluations so far
EVALUATION_COLUMNS = ("agent", "env_steps", "episodes", "mean_reward", "std_reward", "epsilon", "wall_s", "eval_s")


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    umask = os.umask(0)
    os.umask(umask)
    os.fchmod(fd, 0o666 & ~umask)  # as open() would create it, not mkstemp's 0600
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path: Path, data: Any) -> None:
    write_atomic(path, (json.dumps(data, indent=1) + "\n").encode())


def prepare_new(run_dir: Path) -> None:
    """Refuse a directory that already holds files; create it otherwise."""
    if run_dir.exists() and (not run_dir.is_dir() or any(p.name != LOCK for p in run_dir.iterdir())):
        if (run_dir / CONFIG).exists():
            raise RunDirError(f"output directory {run_dir} already holds another run; choose a new --out, "
                              f"or `lunar-dqn resume {run_dir}` to continue it")
        raise RunDirError(f"output directory {run_dir} already holds other files (not a run); choose a new "
                          "--out, or an empty directory")
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        probe = run_dir / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise RunDirError(f"cannot write to {run_dir}: {exc.strerror}; choose another --out") from None


LOCK = ".lock"


class RunLock:
    """An exclusive lock on a run directory for the life of a process (``fcntl.flock``: the kernel
    drops it when the holder dies, so a lock left by a dead process is simply taken over). The
    file holds the holder's PID, to name it in the refusal."""

    def __init__(self, run_dir: Path):
        import fcntl

        self.path = run_dir / LOCK
        try:
            self.handle = self.path.open("a+")
        except OSError as exc:
            raise RunDirError(f"cannot write to {run_dir}: {exc.strerror}; choose another --out") from None
        try:
            fcntl.flock(self.handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self.handle.seek(0)
            holder = self.handle.read().strip() or "another process"
            self.handle.close()
            raise RunDirError(f"{run_dir} is in use by process {holder}; wait for it to finish or stop it "
                              "first") from None
        self.handle.seek(0)
        self.handle.truncate()
        self.handle.write(str(os.getpid()))
        self.handle.flush()

    def release(self) -> None:
        self.handle.close()


def save_configs(run_dir: Path, configs: Sequence[Config]) -> None:
    """config.yaml: the package version and every agent's full config."""
    data = {"lunar_dqn_version": __version__, "agents": [c.to_dict() for c in configs]}
    write_atomic(run_dir / CONFIG, yaml.safe_dump(data, sort_keys=False).encode())


def load_configs(run_dir: Path) -> list[Config]:
    """The agents' configs of an existing run (validated)."""
    path = run_dir / CONFIG
    if not path.is_file():
        raise RunDirError(f"{run_dir} holds no run ({CONFIG} missing); give a directory made by `lunar-dqn train`")
    try:
        data = yaml.safe_load(path.read_text())
        agents = data["agents"]
        configs = [Config.from_saved(a) for a in agents]
    except ConfigError as exc:
        raise RunDirError(f"{path} is invalid: {exc}") from None
    except (yaml.YAMLError, KeyError, TypeError, UnicodeDecodeError):
        raise RunDirError(f"{path} is not a lunar-dqn run config; it may be corrupt") from None
    check_population(configs)
    return configs


class CsvLog:
    """An append-only CSV whose length at a checkpoint is remembered, so resume can rewind it."""

    def __init__(self, path: Path, columns: Sequence[str], rewind_to: int | None = None):
        self.path = path
        if rewind_to is None:
            with path.open("w", newline="") as handle:
                csv.writer(handle).writerow(columns)
        else:
            with path.open("r+b") as handle:
                handle.truncate(rewind_to)
        self.handle = path.open("a", newline="")
        self.writer = csv.writer(self.handle)

    def write(self, row: Sequence[Any]) -> None:
        """Append a row; it reaches the file at once (for `tail -f`), the disk at the next flush."""
        self.writer.writerow([_fmt(v) for v in row])
        self.handle.flush()

    def flush(self) -> int:
        """Flush to disk and return the file's length in bytes (the checkpoint's mark)."""
        self.handle.flush()
        os.fsync(self.handle.fileno())
        return self.handle.tell()

    def close(self) -> None:
        self.handle.close()


def _fmt(value: Any) -> Any:
    if isinstance(value, float):
        return "" if value != value else f"{value:.6g}"
    return value


def read_evaluations(run_dir: Path) -> dict[int, list[tuple[int, float]]]:
    """Per agent, its periodic evaluations as (env_steps, mean_reward), in the order of
    evaluations.csv (empty where the run has none)."""
    out: dict[int, list[tuple[int, float]]] = {}
    try:
        with (run_dir / EVALUATIONS).open(newline="") as handle:
            for row in csv.DictReader(handle):
                out.setdefault(int(row["agent"]), []).append((int(row["env_steps"]), float(row["mean_reward"])))
    except (OSError, KeyError, ValueError):
        return {}
    return out
