"""The run directory: its file names, atomic writes, the CSV logs that resume can rewind, and one
reader for each of its files.

Files others read (config, results, model, checkpoint) are written beside their final name and
renamed into place, so a crash leaves the old version or the new one, never half of one.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from lunar_dqn.config import Config, check_population
from lunar_dqn.errors import ConfigError, RunDirError
from lunar_dqn.version import __version__

if TYPE_CHECKING:  # numpy loads on use: the command line imports this module
    import numpy as np

CONFIG = "config.yaml"
EPISODES = "episodes.csv"
EVALUATIONS = "evaluations.csv"
TEST = "test.json"
MODEL = "model.safetensors"
CHECKPOINT = "checkpoint/state.safetensors"
CURVE = "learning_curve.png"
VIDEOS = "videos"

EPISODE_COLUMNS = ("agent", "episode", "env_steps", "reward", "length", "epsilon", "loss", "env", "wall_s")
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


def check_new(run_dir: Path) -> None:
    """Refuse (:class:`RunDirError`) a ``--out`` for a new run that a training holds or that
    already holds files; writes nothing (what :func:`prepare_new` checks, before torch loads)."""
    holder = RunLock.holder(run_dir) if (run_dir / CONFIG).is_file() else None
    if holder is not None:
        raise RunDirError(still_training(run_dir, holder))
    if run_dir.exists() and (not run_dir.is_dir() or any(p.name != LOCK for p in run_dir.iterdir())):
        if (run_dir / TEST).exists():  # finished: there is nothing to resume
            raise RunDirError(f"output directory {run_dir} already holds a finished run; choose a new --out, "
                              f"or `lunar-dqn evaluate {run_dir}` to test it again")
        if (run_dir / CONFIG).exists():
            raise RunDirError(f"output directory {run_dir} already holds another run; choose a new --out, "
                              f"or `lunar-dqn resume {run_dir}` to continue it")
        raise RunDirError(f"output directory {run_dir} already holds other files (not a run); choose a new "
                          "--out, or an empty directory")


def check_resumable(run_dir: Path) -> None:
    """Refuse (:class:`RunDirError`) to resume a run that a training holds or that is complete;
    writes nothing (what :func:`claimed` checks first, before torch loads)."""
    holder = RunLock.holder(run_dir) if (run_dir / CONFIG).is_file() else None
    if holder is not None:
        raise RunDirError(still_training(run_dir, holder))
    if (run_dir / TEST).exists():
        raise RunDirError(f"{run_dir} is already complete ({TEST} exists); nothing to resume")


def prepare_new(run_dir: Path) -> None:
    """Refuse a directory that already holds files; create it otherwise."""
    check_new(run_dir)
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
    file holds the holder's PID, to name it in the refusal; a finished run's lock file is removed
    (:meth:`release`), so a lock taken on a file just removed is taken again on the new one."""

    def __init__(self, run_dir: Path):
        import fcntl

        self.path = run_dir / LOCK
        for _ in range(100):  # a finished holder may remove the file between our open and our lock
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
                if (run_dir / CONFIG).is_file():  # a run: its training is what holds it
                    raise RunDirError(still_training(run_dir, holder)) from None
                raise RunDirError(f"{run_dir} is in use by process {holder}; wait for it to finish or stop it "
                                  "first") from None
            try:
                if os.stat(self.path).st_ino == os.fstat(self.handle.fileno()).st_ino:
                    break
            except FileNotFoundError:
                pass
            self.handle.close()  # locked a removed file: lock the one at the path now
        self.handle.seek(0)
        self.handle.truncate()
        self.handle.write(str(os.getpid()))
        self.handle.flush()

    @staticmethod
    def holder(run_dir: Path) -> str | None:
        """The process that holds ``run_dir``'s lock now (its PID as written, or "another
        process"), or None where no process holds it: a look that takes no lock."""
        import fcntl

        try:
            handle = (run_dir / LOCK).open("r")
        except OSError:
            return None
        with handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                return handle.read().strip() or "another process"
            fcntl.flock(handle, fcntl.LOCK_UN)
        return None

    def release(self, remove: bool = False) -> None:
        """Unlock, then close (an explicit unlock also frees the lock where a forked process, an env
        pool's helper, still holds a copy of the descriptor); ``remove``: delete the lock file
        first, while still holding it (a finished run keeps no ``.lock``)."""
        import fcntl

        if not self.handle.closed:
            if remove:
                self.path.unlink(missing_ok=True)
            fcntl.flock(self.handle, fcntl.LOCK_UN)
        self.handle.close()


def still_training(run_dir: Path, holder: str) -> str:
    """Why a run held by process ``holder`` cannot be evaluated or resumed now, and where to follow
    it: the terminal that started it, and its TensorBoard events."""
    pid = f"process {holder}" if holder.isdigit() else holder
    return (f"{run_dir} is still training ({pid}); its progress shows in the terminal that started it and in "
            f"`tensorboard --logdir {run_dir}`; wait for it to finish (or stop it with Ctrl-C there, then "
            f"`lunar-dqn resume {run_dir}`)")


def remove_unstarted(folder: Path, files: Sequence[str], folders: Sequence[str], existed: bool) -> None:
    """Undo a start that trained nothing: remove ``files`` and the lock from ``folder``, and the
    trees ``folders``, then ``folder`` itself unless it ``existed`` before (or something else has
    appeared in it), so that the same --out works again."""
    import shutil

    for name in (*files, LOCK):
        (folder / name).unlink(missing_ok=True)
    for name in folders:
        shutil.rmtree(folder / name, ignore_errors=True)
    if not existed:
        with contextlib.suppress(OSError):
            folder.rmdir()


@contextlib.contextmanager
def claimed(run_dir: Path, *, fresh: bool, resumes_from: str = CHECKPOINT) -> Iterator[RunLock]:
    """``run_dir`` taken for one training, for the ``with``, by whoever trains in it (the trainer
    only writes there): ``fresh``, a new run (the directory made; it must be empty), otherwise one
    to resume (a run directory holding ``resumes_from``, not finished). The checks come before the
    lock, so a refusal writes nothing. Holds :class:`RunLock`; a finished run's lock file goes
    (test.json exists), and a new run that wrote nothing but the lock before the ``with`` raised
    (a bad env, device or compile) leaves no folder that it made (``runs/`` too)."""
    made = [p for p in (run_dir, *run_dir.parents) if not p.exists()]  # innermost first
    if fresh:
        prepare_new(run_dir)  # a run still training first: the hints after it would be refused
    elif not run_dir.is_dir():
        raise RunDirError(f"{run_dir} is not a run directory; give a directory made by `lunar-dqn train`")
    else:
        check_resumable(run_dir)
        if not (run_dir / resumes_from).exists():
            raise RunDirError(f"{run_dir} has no checkpoint to resume from; start it again with `lunar-dqn train`")
    lock = RunLock(run_dir)
    try:
        yield lock
    except BaseException:
        if fresh and run_dir.is_dir() and all(p.name == LOCK for p in run_dir.iterdir()):
            (run_dir / LOCK).unlink(missing_ok=True)
            for folder in made:
                with contextlib.suppress(OSError):  # not empty: something else appeared in it
                    folder.rmdir()
        raise
    finally:
        lock.release(remove=(run_dir / TEST).exists())


@contextlib.contextmanager
def locked(folder: Path) -> Iterator[None]:
    """Hold :class:`RunLock` on ``folder`` (created) for the ``with``: one runner per experiment or
    tuning directory at a time (the refusal names the process that holds it)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunDirError(f"cannot write to {folder}: {exc.strerror}; choose another --out") from None
    lock = RunLock(folder)
    try:
        yield
    finally:
        lock.release()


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


def read_mapping(path: Path, key: str, corrupt: str) -> dict[str, Any]:
    """A YAML file holding a mapping whose ``key`` is a mapping; anything else raises
    :class:`RunDirError` ``corrupt``."""
    try:
        data = yaml.safe_load(path.read_text())
        if not isinstance(data, dict) or not isinstance(data.get(key), dict):
            raise ValueError
        return data
    except (yaml.YAMLError, ValueError, UnicodeDecodeError):
        raise RunDirError(corrupt) from None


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


# ---------------------------------------------------------------------------------------------
# reading a run's files: one reader per file, for every caller; a missing or damaged file raises
# RunDirError, one line


@contextlib.contextmanager
def _reading(path: Path) -> Iterator[None]:
    """Turn a missing, unreadable or damaged run file into one :class:`RunDirError` line."""
    try:
        yield
    except FileNotFoundError:
        raise RunDirError(f"{path.parent} has no {path.name}: not a finished lunar-dqn run") from None
    except OSError as exc:
        raise RunDirError(f"cannot read {path}: {exc.strerror}") from None
    except (KeyError, TypeError, ValueError, csv.Error):  # a key, column or cell missing or not a number
        raise RunDirError(f"{path} is not a lunar-dqn {path.name}; it may be corrupt") from None


def read_test(run_dir: Path) -> dict[str, Any]:
    """test.json: ``{"wall_s": seconds the run took, "agents": [one entry per agent]}``; an entry
    holds ``agent``, ``seed``, ``diverged``, ``episodes``, ``env_steps``, ``tested_weights``,
    ``tested_env_step`` and, where the agent was tested, its test summary (``mean``, ``std``,
    ``rewards`` of shape (trials, episodes), ``solved``, ...)."""
    with _reading(run_dir / TEST):
        data = json.loads((run_dir / TEST).read_text())
        if not isinstance(data["agents"], list):
            raise TypeError
        return data


def _read_columns(path: Path, columns: Sequence[str]) -> dict[int, dict[str, np.ndarray]]:
    """A CSV log as ``{agent: {column: float64 array, rows in file order}}`` for every column but
    ``agent``; NaN where a cell is empty."""
    import numpy as np

    rows: dict[int, list[dict[str, str]]] = {}
    with _reading(path), path.open(newline="") as handle:
        for row in csv.DictReader(handle):
            rows.setdefault(int(row["agent"]), []).append(row)
        return {agent: {key: np.array([_cell(r, key) for r in items]) for key in columns if key != "agent"}
                for agent, items in rows.items()}


def _cell(row: dict[str, str], key: str) -> float:
    """One cell as a float: NaN where empty, 0 where a file written before the column existed
    lacks it (episodes.csv's ``env``: one env per agent)."""
    value = row.get(key)
    return 0.0 if value is None else float(value) if value != "" else math.nan


def read_episodes(run_dir: Path) -> dict[int, dict[str, np.ndarray]]:
    """episodes.csv as columns per agent, one value per episode: ``{agent: {"episode" (from 0),
    "env_steps" (at its end), "reward", "length" (steps), "epsilon", "loss" (NaN before learning
    starts), "wall_s" (seconds since the run started), "env" (which of the agent's envs ran it)}}``."""
    return _read_columns(run_dir / EPISODES, EPISODE_COLUMNS)


def read_evaluations(run_dir: Path) -> dict[int, dict[str, np.ndarray]]:
    """evaluations.csv as columns per agent, one value per periodic evaluation: ``{agent:
    {"env_steps", "episodes" (at the evaluation), "mean_reward", "std_reward" (of its greedy
    episodes), "epsilon", "wall_s", "eval_s" (seconds)}}``; empty where the run has none."""
    return _read_columns(run_dir / EVALUATIONS, EVALUATION_COLUMNS) if (run_dir / EVALUATIONS).is_file() else {}


# A population's CSV logs and those of its parts (a worker's share, one agent as a run of its own)
# hold the same rows with the agent column renumbered: split and merge keep every other byte.


def _rows(path: Path) -> tuple[str, list[tuple[int, str]]]:
    """A CSV log's header line and its rows as (agent, the rest of the line), line ends kept."""
    header, *lines = path.read_text().splitlines(keepends=True)
    return header, [(int(agent), rest) for agent, sep, rest in (line.partition(",") for line in lines) if sep]


def _write_rows(path: Path, header: str, rows: Sequence[tuple[int, str]]) -> int:
    data = (header + "".join(f"{agent},{rest}" for agent, rest in rows)).encode()
    write_atomic(path, data)
    return len(data)


def split_csv(source: Path, dest: Path, start: int, stop: int) -> int:
    """Write to ``dest`` the rows of agents ``start``..``stop - 1`` of the CSV log ``source``,
    renumbered from 0 (the log those agents would have as a run of their own); its length in bytes."""
    header, rows = _rows(source)
    return _write_rows(dest, header, [(agent - start, rest) for agent, rest in rows if start <= agent < stop])


def merge_csv(dest: Path, sources: Sequence[Path], offsets: Sequence[int], num_envs: int = 1) -> int:
    """The inverse of :func:`split_csv`: write to ``dest`` the rows of the CSV logs ``sources``,
    each one's agents shifted by its offset, in a one-process run's order (by tick, then agent:
    all agents step their ``num_envs`` envs in lockstep and each tick writes its rows in agent
    order; a row's tick is its env steps / ``num_envs`` rounded up, as an agent's last tick may
    step only some of its envs); its length in bytes."""
    parts = [_rows(source) for source in sources]
    rows = [(offset + agent, rest) for (_, share), offset in zip(parts, offsets, strict=True) for agent, rest in share]
    step = parts[0][0].rstrip("\r\n").split(",").index("env_steps") - 1   # its place in a row's rest
    rows.sort(key=lambda row: (-(-int(row[1].split(",")[step]) // num_envs), row[0]))
    return _write_rows(dest, parts[0][0], rows)
