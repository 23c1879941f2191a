"""Run-time settings the library owns, so that the Python API, the CLI and every worker process run
alike: torch threads and the env pools' processes (denormal flushing: :mod:`lunar_dqn.core.devices`;
``torch.compile``: :mod:`lunar_dqn.training.compiling`; the user's view: docs/cli.md, "Threads and
compilation").

One torch thread per process unless told otherwise (:func:`set_threads`, ``OMP_NUM_THREADS``): a
small MLP's operations are too short to split, and a second thread only contends with the
environment and other runs for the cores (two threads on two busy cores once made a small training
35× slower).
"""

from __future__ import annotations

import os
import sys

import torch

from lunar_dqn.errors import ConfigError

_threads: int | None = None
_env_processes: int | None = None

# a second process for an env pool from this many slots: below it the pipe's round trip (~40 µs a
# step here) outweighs half the env steps (docs/benchmarks.md, "the second core")
ENV_PROCESS_MIN_SLOTS = 32

def set_threads(count: int | None) -> None:
    """Use ``count`` torch threads in this process from now on (``None``: back to the default,
    ``OMP_NUM_THREADS`` or 1)."""
    global _threads
    if count is not None and count < 1:
        raise ConfigError(f"threads={count} is invalid: expected at least 1")
    _threads = count
    apply_threads()


def threads() -> int:
    """The number of torch threads the library uses: :func:`set_threads`, else ``OMP_NUM_THREADS``, else 1."""
    if _threads is not None:
        return _threads
    env = os.environ.get("OMP_NUM_THREADS", "")
    return int(env) if env.isdigit() and int(env) >= 1 else 1


def apply_threads() -> None:
    """Set torch's intra-op threads to :func:`threads` (called when training or evaluating starts)."""
    if torch.get_num_threads() != threads():
        torch.set_num_threads(threads())


def set_env_processes(count: int | None) -> None:
    """Step env pools in ``count`` processes (1 or 2) from now on; ``None``: the library's choice
    (:func:`env_processes`). A worker of a population's process pool sets 1: its siblings have the
    cores."""
    global _env_processes
    if count not in (None, 1, 2):
        raise ConfigError(f"env processes={count} is invalid: expected 1 or 2")
    _env_processes = count


def env_processes(slots: int) -> int:
    """Processes to step an evaluation pool of ``slots`` envs in: 2 on Linux where this process may
    run on two cores or more (its CPU affinity: ``taskset -c 0`` gives 1), a core looks free (the
    1-minute load average, this process included, under cores − 0.5) and the pool has at least
    :data:`ENV_PROCESS_MIN_SLOTS` slots; else 1. :func:`set_env_processes` or
    ``LUNAR_DQN_ENV_PROCESSES`` (1 or 2) decide instead. Measured here (docs/benchmarks.md, "the
    second core"): 1.5-1.6x faster tests on an idle second core, 1.1-1.4x slower on a busy
    one, hence the load test."""
    wanted = _env_processes
    env = os.environ.get("LUNAR_DQN_ENV_PROCESSES", "")
    if wanted is None and env in ("1", "2"):
        wanted = int(env)
    if wanted is not None:
        return wanted if slots >= 2 else 1
    if slots < ENV_PROCESS_MIN_SLOTS or not sys.platform.startswith("linux"):  # the helper is forked
        return 1
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float(cores)
    return 2 if cores >= 2 and load < cores - 0.5 else 1
