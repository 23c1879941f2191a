"""Run-time settings the library owns, so that the Python API, the CLI and every worker process run
alike: torch threads, denormal flushing (:mod:`lunar_dqn.devices`) and ``torch.compile`` (the
user's view: docs/cli.md, "Threads and compilation").

One torch thread per process unless told otherwise (:func:`set_threads`, ``OMP_NUM_THREADS``): a
small MLP's operations are too short to split, and a second thread only contends with the
environment and other runs for the cores (two threads on two busy cores once made a small training
35× slower). The gradient step compiles with inductor (C++ on the CPU, Triton on a GPU).
"""

from __future__ import annotations

import functools
import importlib.util
import os
import shutil
import sys
import sysconfig
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from lunar_dqn.config import Config
from lunar_dqn.errors import ConfigError
from lunar_dqn.learner import Learner, StepFn, gradient_steps

if TYPE_CHECKING:
    from lunar_dqn.memory import ReplayMemory

_threads: int | None = None
_env_processes: int | None = None

# a second process for an env pool from this many slots: below it the pipe's round trip (~40 µs a
# step here) outweighs half the env steps (docs/benchmarks.md, "the second core")
ENV_PROCESS_MIN_SLOTS = 32

# `compile: auto` compiles when an agent's budget holds at least this many gradient steps: a cold
# compile costs 10-30 s here and saves about 0.3-0.5 ms a step (docs/benchmarks.md, learner step)
COMPILE_PAYS_AFTER = 30_000
EPISODE_STEPS_GUESS = 300  # env steps per episode, to size an episode budget (LunarLander: 200-1000)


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


def _prepare_compile() -> None:
    # before inductor is imported: importing it fixes its cache folder for the process
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "lunar-dqn" / "inductor"
    os.environ.setdefault("TORCHINDUCTOR_CACHE_DIR", str(cache))
    import torch._inductor.config  # noqa: F401  (slow: only when compiling)

    # one graph per population shape (K, network, batch): an experiment's worker meets many
    torch._dynamo.config.recompile_limit = max(torch._dynamo.config.recompile_limit, 64)
    # trust the CPU's reported vector ISA instead of test-building a module per ISA at every
    # start (about 3 s of each warm start here); TORCHINDUCTOR_VEC_ISA_OK=0 restores the check
    if "TORCHINDUCTOR_VEC_ISA_OK" not in os.environ:
        torch._inductor.config.cpp.vec_isa_ok = True


@functools.cache
def compile_works(device: str = "cpu") -> str:
    """``""`` where inductor has what it builds with (a C++ compiler and the Python headers; Triton
    on a GPU), else why not, in one line. A build that still fails is caught when the step is
    first compiled (:meth:`lunar_dqn.learner.Learner.warm_up`)."""
    compiler = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++") or shutil.which("clang++")
    if not compiler:
        return "torch.compile needs a C++ compiler and none was found (install gcc)"
    if not (Path(sysconfig.get_paths()["include"]) / "Python.h").exists():
        return "torch.compile needs the Python headers (Python.h), which are not installed"
    if device == "cuda" and importlib.util.find_spec("triton") is None:
        return "torch.compile on a GPU needs Triton, which is not installed"
    return ""


def gradient_steps_in_budget(config: Config) -> int:
    """About how many gradient steps one agent's budget holds."""
    kind, amount = config.budget
    env_steps = amount if kind == "env_steps" else amount * EPISODE_STEPS_GUESS
    return max(env_steps - config.learning_starts, 0) // config.train_every * config.gradient_steps


def resolve_compile(configs: Sequence[Config], device: torch.device) -> tuple[bool, str]:
    """Whether to compile the gradient step for this population, and a one-line note when
    ``auto`` runs eager although compiling would pay."""
    requested = configs[0].compile
    if requested == "off":
        return False, ""
    if requested == "auto" and max(gradient_steps_in_budget(c) for c in configs) < COMPILE_PAYS_AFTER:
        return False, ""
    problem = compile_works(device.type)
    if problem and requested == "on":
        raise ConfigError(f"compile=on but {problem}; or use --set compile=off")
    if problem:
        return False, f"compile auto: running eager, since {problem}"
    return True, ""


@functools.cache
def compiled_step() -> StepFn:
    """:func:`lunar_dqn.learner.gradient_steps` through ``torch.compile`` (static shapes: one graph
    per population shape and number of steps per call, built once and cached on disk)."""
    _prepare_compile()
    return torch.compile(gradient_steps, dynamic=False, fullgraph=True)


def step_function(compiled: bool) -> StepFn:
    """The gradient step to train with: compiled, or the plain function."""
    return compiled_step() if compiled else gradient_steps


def build_step(learner: Learner, memory: ReplayMemory, configs: Sequence[Config]) -> tuple[float, str]:
    """Build ``learner``'s compiled step now, on a sample of the still empty ``memory`` shaped
    like the real ones (as many gradient steps as a tick can take: a phase every train_every of
    its E env steps); (seconds it took, "" if it built). A build that fails (the toolchain:
    compiler, headers, ...) puts the learner on the eager step, which is always there, and says
    why; under ``compile: on`` it raises :class:`ConfigError` instead."""
    began = time.monotonic()
    steps = max(c.gradient_steps * -(-c.num_envs // c.train_every) for c in configs)
    try:
        learner.warm_up(memory.warm_up_sample(steps))
    except Exception as exc:
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:160]
        if configs[0].compile == "on":
            raise ConfigError(f"compile=on but torch.compile failed ({reason}); use --set compile=off") from None
        learner.step_fn = step_function(False)
        return time.monotonic() - began, f"compile auto: running eager, since torch.compile failed ({reason})"
    return time.monotonic() - began, ""


def step_as_saved(compiled: bool, learner: Learner, memory: ReplayMemory,
                  configs: Sequence[Config]) -> tuple[float, str]:
    """Put ``learner`` on the way of stepping that a checkpoint was trained with (``compiled`` or
    eager), so that a resume goes on exactly, building the compiled step if it must; (seconds the
    build took, why the step cannot be compiled here: "" if it can or need not be)."""
    learner.step_fn = step_function(compiled)
    if not compiled:
        return 0.0, ""
    problem = compile_works(learner.device.type)
    if problem:
        return 0.0, problem
    return build_step(learner, memory, configs)
