"""The final test's speed: greedy episodes of an untrained (hovering) lander, by episodes in flight.

An untrained lander hovers to the 1,000-step limit, so the paper's test (10 x 100 episodes) is a
million environment steps. The Evaluator steps ``parallel`` episodes per agent at once (one batched
forward per step across them); this measures the seconds per 1,000 such episodes for several
``parallel`` and, as the floor, Gymnasium's own step with random actions. Fewer episodes than
1,000 are played (``--episodes``) and the time scaled: every episode is 1,000 steps long.

    python benchmarks/final_test_speed.py --episodes 32 --parallel 16 32 --no-write
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import torch
from _report import command_line, publish

from lunar_dqn import runtime
from lunar_dqn.envs import make_env
from lunar_dqn.evaluate import Evaluator, test_seeds
from lunar_dqn.networks import Layout


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def raw_step_us(steps: int) -> float:
    """µs per LunarLander-v3 step with random actions (the floor of any test)."""
    env = make_env("LunarLander-v3")
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 4, steps)
    began = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(int(a))
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - began
    env.close()
    return 1e6 * elapsed / steps


def time_test(episodes: int, parallel: int) -> tuple[float, float]:
    """(s per 1,000 episodes, mean episode length) of the untrained default network."""
    layout = Layout((8, 256, 128, 4))
    layers = layout.unpack(layout.init([0]))

    def q_fn(obs: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return layout.forward(layers, obs)

    evaluator = Evaluator("LunarLander-v3", {}, 1, parallel)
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
    parser.add_argument("--no-write", action="store_true", help="print only; leave docs/benchmarks.md alone")
    args = parser.parse_args()
    runtime.apply_threads()
    floor = raw_step_us(20_000)
    rows = []
    for parallel in args.parallel:
        per_1000, length = time_test(args.episodes, parallel)
        rows.append(f"| {parallel} | {length:,.0f} | {per_1000:,.0f} | {1e3 * per_1000 / length:,.0f} |")
    floor_row = f"| Gymnasium alone, random actions | 1,000 | {floor * 1e3 / 1e3:,.0f} | {floor:,.0f} |"
    block = "\n".join([
        "## The final test of an untrained lander",
        "",
        f"`{command_line()}` on {cpu_name()} ({os.cpu_count()} cores), one torch thread. "
        f"{args.episodes} greedy episodes per row of an untrained default network (it hovers to the "
        "1,000-step limit), scaled to the paper's 1,000 test episodes.",
        "",
        "| episodes in flight | mean length | s per 1,000 episodes | µs per env step |",
        "| ---: | ---: | ---: | ---: |",
        *rows,
        floor_row,
    ])
    publish(block, write=not args.no_write)


if __name__ == "__main__":
    main()
