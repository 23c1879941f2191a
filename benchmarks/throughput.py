"""Training throughput: environment steps per second per agent and in total, for presets at
several population sizes K, beside the raw environment's steps/s measured in the same run (the
ceiling). Appends the table, its command and the machine to docs/benchmarks.md.

    python benchmarks/throughput.py --presets paper default --k 1 6 24 --steps 3000
    python benchmarks/throughput.py --device cuda --k 64 128 256 512 --steps 1000   # where a GPU is
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from datetime import date
from pathlib import Path

import numpy as np
import torch
from _report import command_line, machine, publish

import lunar_dqn
from lunar_dqn.core.envs import make_env
from lunar_dqn.io import rundir


def raw_env_steps_per_s(steps: int) -> float:
    """Random actions through one LunarLander-v3, resets included: the ceiling of any trainer."""
    env = make_env("LunarLander-v3")
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 4, steps)
    began = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(int(a))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - began)


def training_steps_per_s(base: lunar_dqn.Config, k: int, steps: int) -> float:
    """Total agent-steps/s of K agents of config ``base`` over ``steps`` env steps each, learning
    from the start (learning_starts = batch size), without evaluations; the final test is excluded."""
    config = base.replace(env_steps=steps, episodes=None, learning_starts=base.batch_size, eval_every=0,
                          test_trials=1, test_episodes=1, checkpoint_every=0)  # base.compile as given
    with tempfile.TemporaryDirectory() as tmp:
        result = lunar_dqn.train(config, Path(tmp) / "run", seeds=k, workers=1)  # one process: its rate
        episodes = rundir.read_episodes(Path(tmp) / "run")
    # wall of the last finished episode / its env steps, per agent: excludes the test and setup,
    # and the compiled step's build (a one-off cost, cached on disk after the first run)
    last = {a: (int(cols["env_steps"][-1]), float(cols["wall_s"][-1])) for a, cols in episodes.items()}
    if not last:
        return k * steps / (result.wall_s - result.compile_s)
    env_steps = sum(s for s, _ in last.values())
    wall = max(w for _, w in last.values()) - result.compile_s
    return env_steps / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["paper", "default"])
    parser.add_argument("--k", nargs="+", type=int, default=[1, 6, 24])
    parser.add_argument("--steps", type=int, default=3000, help="env steps per agent per measurement")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    parser.add_argument("--compile", nargs="+", choices=["off", "on"], default=["off", "on"],
                        help="the gradient step eager, compiled, or both side by side (default)")
    parser.add_argument("--no-docs", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if args.device == "cuda" and not torch.cuda.is_available():
        block = "\n".join([f"## Training throughput on a GPU ({date.today().isoformat()})", "",
                           f"Command: `{command_line()}`  ",
                           f"Not run: this machine ({platform.machine()}, {os.cpu_count()} cores, torch "
                           f"{torch.__version__}) has no CUDA GPU.", "", ""])
        publish(block, not args.no_docs)
        return
    ceiling = raw_env_steps_per_s(20_000)
    lines = [f"Raw LunarLander-v3, random actions, one core: {ceiling:,.0f} steps/s (the ceiling).", "",
             "| preset | K | compile | total agent-steps/s | per agent | total / raw env |",
             "| --- | --- | --- | --- | --- | --- |"]
    for preset in args.presets:
        for k in args.k:
            for mode in args.compile:
                config = lunar_dqn.make_config(preset).replace(device=args.device, compile=mode)
                total = training_steps_per_s(config, k, args.steps)
                lines.append(f"| {preset} | {k} | {mode} | {total:,.0f} | {total / k:,.0f} | {total / ceiling:.2f} |")
                print(lines[-1], flush=True)
    cmd = command_line()
    title = "Training throughput" if args.device == "cpu" else "Training throughput on a GPU"  # one table each
    block = "\n".join([f"## {title} ({date.today().isoformat()})", "", f"Command: `{cmd}`  ",
                       f"Machine: {machine()}, "
                       f"{args.threads} thread(s), device {args.device}"
                       f"{' (' + torch.cuda.get_device_name() + ')' if args.device == 'cuda' else ''}; "
                       f"{args.steps} env steps per agent, learning from the first batch; a compiled "
                       "run's build (warm-up) is excluded.",
                       "", *lines, "", ""])
    publish(block, not args.no_docs)


if __name__ == "__main__":
    main()
