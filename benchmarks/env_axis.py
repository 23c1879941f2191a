"""Environments as an axis, measured: (1) one agent's wall µs per env step at E = 1 (the default
preset) and E = 4, 8, 16, 32 envs, the learner once per tick (``train_every`` = E) with the same
replay ratio as the default (64 sampled transitions per env step: batch 256, ``gradient_steps``
E / 4, at least 1); (2) the compiled gradient step's µs at batch 64-1,024 and G = 1-8 steps per
call for the default network (256/128, double DQN, Huber, 3-step targets), per step and per
sampled transition. Appends both tables to docs/benchmarks.md.

    python benchmarks/env_axis.py                     # both parts
    python benchmarks/env_axis.py --part step         # the gradient step only

(1) trains each config alone for ``learning_starts`` + 1,000 + ``--steps`` env steps and times the
last ``--steps`` from the episode log (:func:`lunar_dqn.apps.tune.clock.us_per_env_step`: no
evaluations; the compiled step's build excluded), in one process, one thread, one after another.
"""

from __future__ import annotations

import argparse
import os
import time
from datetime import date

import numpy as np
import torch
from _report import command_line, machine, publish

import lunar_dqn
from lunar_dqn.apps.tune.clock import us_per_env_step
from lunar_dqn.core import runtime
from lunar_dqn.core.devices import flush_denormals
from lunar_dqn.core.learner import Learner
from lunar_dqn.core.networks import Layout
from lunar_dqn.training import compiling
from lunar_dqn.training.population import learner_spec


def env_configs(envs: list[int]) -> list[tuple[str, lunar_dqn.Config]]:
    base = lunar_dqn.make_config("default")
    out = []
    for e in envs:
        if e == 1:
            out.append(("default (E 1, train_every 4, 4 x 64)", base))
            continue
        steps = max(1, e // 4)
        out.append((f"E {e}, train_every {e}, {steps} x 256",
                    base.replace(num_envs=e, train_every=e, gradient_steps=steps, batch_size=256)))
    return out


def step_us(batch: int, per_call: int, calls: int) -> float:
    """µs per gradient step of the compiled default step at ``batch``, ``per_call`` steps a call."""
    config = lunar_dqn.make_config("default", overrides={"batch_size": batch, "learning_starts": max(1000, batch)})
    layout = Layout((8, *config.hidden_sizes, 4), layer_norm=config.layer_norm, dueling=config.dueling)
    learner = Learner(layout, learner_spec([config]), "cpu", compiling.step_function(True))
    gen = torch.Generator().manual_seed(0)
    data = {"obs": torch.randn(per_call, 1, batch, 8, generator=gen),
            "action": torch.randint(0, 4, (per_call, 1, batch), generator=gen),
            "reward": torch.randn(per_call, 1, batch, generator=gen),
            "next_obs": torch.randn(per_call, 1, batch, 8, generator=gen),
            "done": (torch.rand(per_call, 1, batch, generator=gen) < 0.05).float(),
            "horizon": torch.full((per_call, 1, batch), 3.0)}
    mask = np.ones((per_call, 1), dtype=bool)
    for _ in range(5):
        learner.learn(data, mask)
    began = time.perf_counter()
    for _ in range(calls):
        learner.learn(data, mask)
    return (time.perf_counter() - began) / (calls * per_call) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=["both", "envs", "step"], default="both")
    parser.add_argument("--envs", nargs="+", type=int, default=[1, 4, 8, 16, 32])
    parser.add_argument("--steps", type=int, default=10_000, help="env steps timed per config")
    parser.add_argument("--batches", nargs="+", type=int, default=[64, 128, 256, 512, 1024])
    parser.add_argument("--per-call", nargs="+", type=int, default=[1, 2, 4, 8])
    parser.add_argument("--no-docs", action="store_true")
    args = parser.parse_args()
    runtime.apply_threads()
    load_before = os.getloadavg()
    lines = [f"## Environments as an axis ({date.today().isoformat()})", "", f"Command: `{command_line()}`  ",
             f"Machine: {machine()}, one thread."]
    if args.part in ("both", "envs"):
        lines += ["", f"One agent alone, µs per env step over {args.steps:,} env steps after learning_starts + "
                  "1,000 (no evaluations; replay ratio 64 sampled transitions per env step in every row):", "",
                  "| config | µs per env step | env steps/s | ratio to E = 1 |", "| --- | --- | --- | --- |"]
        base = None
        for label, config in env_configs(args.envs):
            us = us_per_env_step(config, args.steps)
            base = base or us
            lines.append(f"| {label} | {us:,.0f} | {1e6 / us:,.0f} | {base / us:.2f}x |")
            print(lines[-1], flush=True)
    if args.part in ("both", "step"):
        lines += ["", "The compiled default gradient step (256/128, double DQN, Huber, 3-step), µs per step "
                  "(µs per sampled transition):", "",
                  "| batch | " + " | ".join(f"G = {g}" for g in args.per_call) + " |",
                  "| --- | " + "--- | " * len(args.per_call)]
        with flush_denormals():
            for batch in args.batches:
                cells = []
                for g in args.per_call:
                    us = step_us(batch, g, max(10, 400 // g))
                    cells.append(f"{us:,.0f} ({us / batch:.2f})")
                lines.append(f"| {batch} | " + " | ".join(cells) + " |")
                print(lines[-1], flush=True)
    load_after = os.getloadavg()
    lines += ["", f"Load average (1, 5, 15 min) before: {', '.join(f'{x:.2f}' for x in load_before)}; after: "
              f"{', '.join(f'{x:.2f}' for x in load_after)}.", "", ""]
    publish("\n".join(lines), not args.no_docs)


if __name__ == "__main__":
    main()
