"""The final test's speed: greedy episodes of a barely trained (hovering) lander, by episodes in flight.

A lander trained for a few thousand steps hovers to the 1,000-step limit, so the paper's test
(10 x 100 episodes) is a million environment steps. The Evaluator steps ``parallel`` episodes
per agent at once (one batched forward per step across them); this measures the seconds per
1,000 such episodes for several ``parallel`` and, as the floor, Gymnasium's own step with
random actions. Fewer episodes than 1,000 are played (``--episodes``) and the time scaled.

    lunar-dqn train --set env_steps=5000 --set compile=off --test-trials 1 --test-episodes 16 --out /tmp/hover
    python benchmarks/final_test_speed.py --model /tmp/hover --episodes 64 --parallel 16 64 16 64
    python benchmarks/final_test_speed.py --model RUN --episodes 256 --parallel 64 64 --processes 1 2

``--processes 1 2`` times each setting with the env pool in one process, then in two (a forked
helper steps half the envs on the second core: the same episodes).
"""

from __future__ import annotations

import argparse
import os
import time

import torch
from _report import command_line, cpu_model, publish
from throughput import raw_env_steps_per_s

from lunar_dqn.core import runtime
from lunar_dqn.core.evaluate import Evaluator, test_seeds
from lunar_dqn.core.networks import Layout
from lunar_dqn.io.checkpoint import load


def time_test(episodes: int, parallel: int, model: str | None, processes: int = 1) -> tuple[float, float]:
    """(s per 1,000 episodes, mean episode length) of ``model`` (a run directory or model file),
    or of the untrained default network, its envs stepped in ``processes`` processes."""
    if model is not None:
        q_fn = load(model, agent=0).batched_q
    else:
        layout = Layout((8, 256, 128, 4))
        layers = layout.unpack(layout.init([0]))

        def q_fn(obs: torch.Tensor) -> torch.Tensor:
            with torch.no_grad():
                return layout.forward(layers, obs)

    evaluator = Evaluator("LunarLander-v3", {}, 1, parallel, processes)
    try:
        began = time.perf_counter()
        _, lengths = evaluator.run(q_fn, test_seeds(1, episodes).reshape(-1))
        elapsed = time.perf_counter() - began
    finally:
        evaluator.close()
    return 1000 * elapsed / episodes, float(lengths.mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=32, help="episodes played per setting (default 32)")
    parser.add_argument("--parallel", type=int, nargs="+", default=[16, 32], help="episodes in flight")
    parser.add_argument("--processes", type=int, nargs="+", default=[1],
                        help="env pool processes to time each setting in, in turn (1 or 2; default 1)")
    parser.add_argument("--model", help="a run directory or model file (default: an untrained network)")
    parser.add_argument("--no-write", action="store_true", help="print only; leave docs/benchmarks.md alone")
    args = parser.parse_args()
    runtime.apply_threads()
    floor = 1e6 / raw_env_steps_per_s(20_000)  # µs per env step with random actions
    rows = []
    for parallel in args.parallel:
        for processes in args.processes:
            per_1000, length = time_test(args.episodes, parallel, args.model, processes)
            rows.append(f"| {parallel} | {processes} | {length:,.0f} | {per_1000:,.0f} | "
                        f"{1e3 * per_1000 / length:,.0f} |")
    floor_row = f"| Gymnasium alone, random actions | 1 | 1,000 | {floor * 1e3 / 1e3:,.0f} | {floor:,.0f} |"
    block = "\n".join([
        "## The final test of a hovering lander",
        "",
        f"`{command_line()}` on {cpu_model()} ({os.cpu_count()} cores), one torch thread. "
        f"{args.episodes} greedy episodes per row of "
        + (f"the model `{args.model}`" if args.model else "an untrained default network")
        + ", scaled to the paper's 1,000 test episodes (a lander trained 5,000 steps hovers to the 1,000-step "
        "limit: a million env steps).",
        "",
        "| episodes in flight | env processes | mean length | s per 1,000 episodes | µs per env step |",
        "| ---: | ---: | ---: | ---: | ---: |",
        *rows,
        floor_row,
    ])
    publish(block, write=not args.no_write)


if __name__ == "__main__":
    main()
