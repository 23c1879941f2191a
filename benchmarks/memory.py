"""Memory: replay-memory bytes per agent, peak resident memory of a K-agent population, and
whether resident memory grows with steps once the replay memory is allocated (it should not:
everything is preallocated). Appends the table, its command and the machine to
docs/benchmarks.md.

    python benchmarks/memory.py --k 60 --steps 2000 --long-steps 30000
"""

from __future__ import annotations

import argparse
import ctypes
import os
import resource
import sys
import tempfile
from datetime import date
from pathlib import Path

import numpy as np
import torch
from _report import command_line, machine, publish

import lunar_dqn
from lunar_dqn.core.memory import ReplayMemory
from lunar_dqn.training.progress import Progress

PAGE = os.sysconf("SC_PAGE_SIZE")
EVAL_ENVS = 16  # parallel episodes per agent in evaluations and the test (evaluate.Evaluator)


def rss_bytes() -> int:
    """This process's resident set size now (Linux /proc/self/statm)."""
    return int(Path("/proc/self/statm").read_text().split()[1]) * PAGE


class _Mallinfo2(ctypes.Structure):
    """glibc's ``struct mallinfo2`` (glibc >= 2.33): every field a size_t, in bytes."""

    _fields_ = [(name, ctypes.c_size_t) for name in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks",
                 "fordblks", "keepcost")]


def _mallinfo2():
    """glibc's ``mallinfo2`` as a callable, or None where the C library has none (musl, macOS)."""
    try:
        fn = ctypes.CDLL(None).mallinfo2
    except (OSError, AttributeError):
        return None
    fn.restype = _Mallinfo2
    return fn


MALLINFO2 = _mallinfo2()


def memory_sample() -> dict[str, int]:
    """Where this process's memory is now, in bytes or counts.

    ``rss``: resident set size. ``heap_used``: bytes that glibc's malloc has handed out and not
    had back (torch's CPU tensors, numpy arrays, Box2D; plus its own large mmapped chunks).
    ``heap_held``: bytes glibc holds from the OS for its heaps, used or free; held minus used is
    freed memory it keeps (fragmentation). ``py_blocks``: objects allocated by Python's own
    allocator (``sys.getallocatedblocks``), which takes its memory from the OS outside malloc.
    The malloc figures are -1 where glibc's ``mallinfo2`` is missing.
    """
    sample = {"rss": rss_bytes(), "py_blocks": sys.getallocatedblocks(), "heap_used": -1, "heap_held": -1}
    if MALLINFO2 is not None:
        info = MALLINFO2()
        sample["heap_used"] = info.uordblks + info.hblkhd
        sample["heap_held"] = info.arena + info.hblkhd
    return sample


def replay_bytes_per_agent(capacity: int, n_step: int, obs_dim: int = 8) -> int:
    """Bytes of one agent's replay tensors, measured from the allocated tensors themselves."""
    tensors, _ = ReplayMemory(1, capacity, obs_dim, n_step=n_step).state()
    return sum(t.numel() * t.element_size() for t in tensors.values())


def run(k: int, steps: int, preset: str) -> tuple[list[tuple[int, dict[str, int]]], float]:
    """Train K agents for ``steps`` env steps each; memory samples (env steps, ``memory_sample()``)
    taken by the progress callback, and the peak RSS of the process (bytes) afterwards."""
    samples: list[tuple[int, dict[str, int]]] = []

    def progress(p: Progress) -> None:
        if p.phase == "train":
            samples.append((p.env_steps, memory_sample()))

    config = lunar_dqn.make_config(preset).replace(env_steps=steps, episodes=None, eval_every=0,
                                                   test_trials=1, test_episodes=1, checkpoint_every=0)
    with tempfile.TemporaryDirectory() as tmp:
        lunar_dqn.train(config, Path(tmp) / "run", seeds=k, progress=progress, workers=1)  # this RSS only
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    return samples, peak


def growth_per_100k(samples: list[tuple[int, dict[str, int]]], start: int, stop: int | None = None,
                    key: str = "rss", unit: float = 2**20) -> float:
    """Least-squares slope of ``key`` over the samples at env steps in [start, stop), per 100k env
    steps, in ``unit`` (MiB by default; nan with fewer than two samples there, or where the
    quantity was not measured)."""
    window = [(s, m[key]) for s, m in samples if s >= start and (stop is None or s < stop)]
    if len(window) < 2 or any(v < 0 for _, v in window):
        return float("nan")
    x = np.array([s for s, _ in window], dtype=float)
    y = np.array([v for _, v in window], dtype=float)
    return float(np.polyfit(x, y, 1)[0] * 100_000 / unit)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="default")
    parser.add_argument("--k", type=int, default=60, help="population size for the peak-memory run")
    parser.add_argument("--steps", type=int, default=2000, help="env steps per agent in the K-agent run")
    parser.add_argument("--long-steps", type=int, default=90_000,
                        help="env steps of the one-agent growth run (longer than the replay memory, so that "
                             "the growth is measured both while the memory fills and once it is full)")
    parser.add_argument("--no-docs", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = lunar_dqn.make_config(args.preset)
    per_agent = replay_bytes_per_agent(config.memory_size, config.n_step)
    base = rss_bytes()
    long_samples, _ = run(1, args.long_steps, args.preset)
    pop_samples, peak = run(args.k, args.steps, args.preset)
    mib = 2**20
    capacity = config.memory_size
    fill_from = min(capacity // 2, 10 * config.learning_starts)  # learning (and the compiled step) under way
    lines = [
        "| quantity | value |", "| --- | --- |",
        f"| replay memory per agent ({config.memory_size:,} transitions of LunarLander-v3) | "
        f"{per_agent / mib:.2f} MiB ({per_agent / config.memory_size:.0f} B per transition) |",
        f"| resident memory before training (Python, torch, gymnasium imported) | {base / mib:.0f} MiB |",
        f"| resident memory while training, K = {args.k} agents of `{args.preset}` (largest sample) | "
        f"{max(m['rss'] for _, m in pop_samples) / mib:.0f} MiB |" if pop_samples else "| (no samples) | |",
        f"| peak resident memory of the process, K = {args.k}, final test included "
        f"({args.k} x {EVAL_ENVS} evaluation envs) | {peak / mib:.0f} MiB |",
        f"| of which replay memory, K × per agent | {args.k * per_agent / mib:.0f} MiB |",
        f"| resident memory growth, one agent, while its replay memory fills (env steps "
        f"{fill_from:,}–{capacity:,}) | {growth_per_100k(long_samples, fill_from, capacity):+.2f} MiB per 100k "
        f"env steps (the replay writes {per_agent / capacity * 100_000 / mib:.2f} MiB per 100k) |",
        f"| resident memory growth, one agent, once its replay memory is full (env steps {capacity:,}–"
        f"{args.long_steps:,}) | {growth_per_100k(long_samples, capacity):+.2f} MiB per 100k env steps |",
        f"| resident memory at the end of that run | {long_samples[-1][1]['rss'] / mib:.0f} MiB |"
        if long_samples else "| resident memory at the end of that run | (no samples) |",
        "| of the full-memory growth: glibc malloc heap in use (tensors, arrays, Box2D) | "
        f"{growth_per_100k(long_samples, capacity, key='heap_used'):+.2f} MiB per 100k env steps |",
        "| of the full-memory growth: glibc malloc heap held from the OS, used or free | "
        f"{growth_per_100k(long_samples, capacity, key='heap_held'):+.2f} MiB per 100k env steps |",
        "| of the full-memory growth: Python objects alive (`sys.getallocatedblocks`) | "
        f"{growth_per_100k(long_samples, capacity, key='py_blocks', unit=1):+,.0f} per 100k env steps |",
    ]
    print("\n".join(lines), flush=True)
    block = "\n".join([f"## Memory ({date.today().isoformat()})", "", f"Command: `{command_line()}`  ",
                       f"Machine: {machine()}, 1 thread. "
                       "RSS sampled by the progress callback about twice a second.", "", *lines, "", ""])
    publish(block, not args.no_docs)


if __name__ == "__main__":
    main()
