"""Choosing the device: the CPU wins for small MLPs, whose cost is dispatch, not arithmetic."""

from __future__ import annotations

import ctypes
import ctypes.util
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

import torch

from lunar_dqn.errors import ConfigError

# Below this many hidden units × agents, a GPU only adds launch and transfer latency to each of
# the thousands of tiny steps per second (see docs/benchmarks.md).
GPU_WORTH_IT = 64 * 512


def resolve_device(requested: str, hidden_sizes: Sequence[int], num_agents: int) -> tuple[torch.device, str]:
    """The device to train on, and a one-line note saying why when ``auto`` chose it."""
    if requested == "cpu":
        return torch.device("cpu"), ""
    if requested == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError("device=cuda but PyTorch sees no CUDA GPU; use --device cpu or auto")
        return torch.device("cuda"), ""
    width = sum(hidden_sizes) * num_agents
    if not torch.cuda.is_available():
        return torch.device("cpu"), ""
    if width < GPU_WORTH_IT:
        return torch.device("cpu"), (f"device auto: using the CPU; a GPU is present but {num_agents} agent(s) "
                                     f"of {list(hidden_sizes)} are too small to gain from it "
                                     "(--device cuda to force it)")
    return torch.device("cuda"), f"device auto: using the GPU for {num_agents} agents of {list(hidden_sizes)}"


@contextmanager
def flush_denormals() -> Iterator[None]:
    """Treat denormal floats as zero on the CPU while training (restored to IEEE afterwards).

    A dead ReLU unit's weights get zero gradients, so their Adam moments decay geometrically into
    the denormal range (below 1.2e-38), where each float operation costs ~40× a normal one: in a
    trained LunarLander net about 40 % of the moments are denormal, and Adam's elementwise passes
    then dominate a step. Flushing changes only values below 1e-38. The setting is per thread
    (x86 MXCSR), so it applies to this process's single compute thread.
    """
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


def _malloc_trim() -> Callable[[int], int] | None:
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
    except (OSError, AttributeError):  # not glibc (macOS, Windows, musl): nothing to do
        return None


_TRIM = _malloc_trim()


def release_free_memory() -> None:
    """Hand the C heap's free pages back to the OS (glibc ``malloc_trim``; a no-op elsewhere).

    A large population's training frees and reallocates megabyte-sized tensors every step, and
    glibc then keeps the freed pages: at K = 60 the resident memory grew by about 2 MB per step
    (0.5 GB to 2.3 GB in 1,500 steps) with no live data behind it. Trimming every 100 steps keeps it
    flat at a cost too small to measure (docs/benchmarks.md, Memory)."""
    if _TRIM is not None:
        _TRIM(0)
