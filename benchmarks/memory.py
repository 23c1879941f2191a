"""Memory: replay-memory bytes per agent, peak resident memory of a K-agent population, and
whether resident memory grows with steps once the replay memory is allocated (it should not:
everything is preallocated). Appends the table, its command and the machine to
docs/benchmarks.md.

    python benchmarks/memory.py --k 60 --steps 2000 --long-steps 30000
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import tempfile
from datetime import date
from pathlib import Path

import numpy as np
import torch
from _report import command_line, publish

import lunar_dqn
from lunar_dqn.memory import ReplayMemory
from lunar_dqn.train import Progress

PAGE = os.sysconf("SC_PAGE_SIZE")
EVAL_ENVS = 16  # parallel episodes per agent in evaluations and the test (evaluate.Evaluator)


def rss_bytes() -> int:
    """This process's resident set size now (Linux /proc/self/statm)."""
    return int(Path("/proc/self/statm").read_text().split()[1]) * PAGE


def replay_bytes_per_agent(capacity: int, n_step: int, obs_dim: int = 8) -> int:
    """Bytes of one agent's replay tensors, measured from the allocated tensors themselves."""
    tensors, _ = ReplayMemory(1, capacity, obs_dim, n_step=n_step).state()
    return sum(t.numel() * t.element_size() for t in tensors.values())


def run(k: int, steps: int, preset: str) -> tuple[list[tuple[int, int]], float]:
    """Train K agents for ``steps`` env steps each; RSS samples (env steps, bytes) taken by the
    progress callback, and the peak RSS of the process (bytes) afterwards."""
    samples: list[tuple[int, int]] = []

    def progress(p: Progress) -> None:
        if p.phase == "train":
            samples.append((p.env_steps, rss_bytes()))

    config = lunar_dqn.make_config(preset).replace(env_steps=steps, episodes=None, eval_every=0,
                                                   test_trials=1, test_episodes=1, checkpoint_every=0)
    with tempfile.TemporaryDirectory() as tmp:
        lunar_dqn.train(config, Path(tmp) / "run", seeds=k, progress=progress, workers=1)  # this RSS only
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    return samples, peak


def growth_per_100k(samples: list[tuple[int, int]], start: int, stop: int | None = None) -> float:
    """Least-squares slope of RSS over the samples at env steps in [start, stop), in MiB per 100k
    env steps (nan with fewer than two samples there)."""
    window = [(s, b) for s, b in samples if s >= start and (stop is None or s < stop)]
    if len(window) < 2:
        return float("nan")
    x = np.array([s for s, _ in window], dtype=float)
    y = np.array([b for _, b in window], dtype=float)
    return float(np.polyfit(x, y, 1)[0] * 100_000 / 2**20)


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
        f"{max(b for _, b in pop_samples) / mib:.0f} MiB |" if pop_samples else "| (no samples) | |",
        f"| peak resident memory of the process, K = {args.k}, final test included "
        f"({args.k} x {EVAL_ENVS} evaluation envs) | {peak / mib:.0f} MiB |",
        f"| of which replay memory, K × per agent | {args.k * per_agent / mib:.0f} MiB |",
        f"| resident memory growth, one agent, while its replay memory fills (env steps "
        f"{fill_from:,}–{capacity:,}) | {growth_per_100k(long_samples, fill_from, capacity):+.2f} MiB per 100k "
        f"env steps (the replay writes {per_agent / capacity * 100_000 / mib:.2f} MiB per 100k) |",
        f"| resident memory growth, one agent, once its replay memory is full (env steps {capacity:,}–"
        f"{args.long_steps:,}) | {growth_per_100k(long_samples, capacity):+.2f} MiB per 100k env steps |",
        f"| resident memory at the end of that run | {long_samples[-1][1] / mib:.0f} MiB |"
        if long_samples else "| resident memory at the end of that run | (no samples) |",
    ]
    print("\n".join(lines), flush=True)
    block = "\n".join([f"## Memory ({date.today().isoformat()})", "", f"Command: `{command_line()}`  ",
                       f"Machine: {platform.machine()}, {os.cpu_count()} cores, torch {torch.__version__}, 1 thread. "
                       "RSS sampled by the progress callback about twice a second.", "", *lines, "", ""])
    publish(block, not args.no_docs)


if __name__ == "__main__":
    main()
