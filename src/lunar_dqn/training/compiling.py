"""``torch.compile`` of the gradient step (inductor: C++ on the CPU, Triton on a GPU): whether a
population compiles (``compile``: auto, on, off), building the step before training starts, and
putting a resumed run back on the way of stepping it was trained with."""

from __future__ import annotations

import functools
import importlib.util
import os
import shutil
import sysconfig
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from lunar_dqn.core.learner import Learner, StepFn, gradient_steps
from lunar_dqn.errors import ConfigError

if TYPE_CHECKING:
    from lunar_dqn.core.memory import ReplayMemory

# `compile: auto` compiles when an agent's budget holds at least this many gradient steps: a cold
# compile costs 10-30 s here and saves about 0.3-0.5 ms a step (docs/benchmarks.md, learner step)
COMPILE_PAYS_AFTER = 30_000
EPISODE_STEPS_GUESS = 300  # env steps per episode, to size an episode budget (LunarLander: 200-1000)




@dataclass(frozen=True)
class CompileSpec:
    """A population's ``compile`` (``"auto"``, ``"on"`` or ``"off"``), about how many gradient steps
    its largest budget holds (``auto`` compiles from :data:`COMPILE_PAYS_AFTER`), and the most
    gradient steps one tick can take (the compiled graph's G). The builder makes it
    (:func:`lunar_dqn.training.population.compile_spec`)."""

    requested: str
    budget_steps: int
    tick_steps: int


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
    first compiled (:meth:`lunar_dqn.core.learner.Learner.warm_up`)."""
    compiler = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++") or shutil.which("clang++")
    if not compiler:
        return "torch.compile needs a C++ compiler and none was found (install gcc)"
    if not (Path(sysconfig.get_paths()["include"]) / "Python.h").exists():
        return "torch.compile needs the Python headers (Python.h), which are not installed"
    if device == "cuda" and importlib.util.find_spec("triton") is None:
        return "torch.compile on a GPU needs Triton, which is not installed"
    return ""


def resolve_compile(spec: CompileSpec, device: torch.device) -> tuple[bool, str]:
    """Whether to compile the gradient step for this population, and a one-line note when
    ``auto`` runs eager although compiling would pay."""
    requested = spec.requested
    if requested == "off":
        return False, ""
    if requested == "auto" and spec.budget_steps < COMPILE_PAYS_AFTER:
        return False, ""
    problem = compile_works(device.type)
    if problem and requested == "on":
        raise ConfigError(f"compile=on but {problem}; or use --set compile=off")
    if problem:
        return False, f"compile auto: running eager, since {problem}"
    return True, ""


@functools.cache
def compiled_step() -> StepFn:
    """:func:`lunar_dqn.core.learner.gradient_steps` through ``torch.compile`` (static shapes: one graph
    per population shape and number of steps per call, built once and cached on disk)."""
    _prepare_compile()
    return torch.compile(gradient_steps, dynamic=False, fullgraph=True)


def step_function(compiled: bool) -> StepFn:
    """The gradient step to train with: compiled, or the plain function."""
    return compiled_step() if compiled else gradient_steps


def build_step(learner: Learner, memory: ReplayMemory, spec: CompileSpec) -> tuple[float, str]:
    """Build ``learner``'s compiled step now, on a sample of the still empty ``memory`` shaped
    like the real ones (as many gradient steps as a tick can take: a phase every train_every of
    its E env steps); (seconds it took, "" if it built). A build that fails (the toolchain:
    compiler, headers, ...) puts the learner on the eager step, which is always there, and says
    why; under ``compile: on`` it raises :class:`ConfigError` instead."""
    began = time.monotonic()
    try:
        learner.warm_up(memory.warm_up_sample(spec.tick_steps))
    except Exception as exc:
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:160]
        if spec.requested == "on":
            raise ConfigError(f"compile=on but torch.compile failed ({reason}); use --set compile=off") from None
        learner.step_fn = step_function(False)
        return time.monotonic() - began, f"compile auto: running eager, since torch.compile failed ({reason})"
    return time.monotonic() - began, ""


def step_as_saved(compiled: bool, learner: Learner, memory: ReplayMemory,
                  spec: CompileSpec) -> tuple[float, str]:
    """Put ``learner`` on the way of stepping that a checkpoint was trained with (``compiled`` or
    eager), so that a resume goes on exactly, building the compiled step if it must; (seconds the
    build took, why the step cannot be compiled here: "" if it can or need not be)."""
    learner.step_fn = step_function(compiled)
    if not compiled:
        return 0.0, ""
    problem = compile_works(learner.device.type)
    if problem:
        return 0.0, problem
    return build_step(learner, memory, spec)
