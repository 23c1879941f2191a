"""Microseconds per gradient step, side by side in one run: the learner of a baseline commit (the
eager step before the compiled learner), today's step eager, and today's step compiled
(``torch.compile``). Cases: the ``default`` preset at K = 1 and the ``paper`` preset at K = 1, 6,
12, 24 (K agents per population, 256/128). The three are measured in alternating rounds on the
same batches, so the machine's load falls on all alike; each figure is the median over rounds.
Appends the table to docs/benchmarks.md.

    python benchmarks/learner_step.py --baseline e4f4e36
"""

from __future__ import annotations

import argparse
import importlib.util
import platform
import subprocess
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

import numpy as np
import torch
from _report import command_line, publish

import lunar_dqn
from lunar_dqn.core import runtime
from lunar_dqn.core.devices import flush_denormals
from lunar_dqn.core.learner import Learner
from lunar_dqn.core.networks import Layout
from lunar_dqn.training import compiling
from lunar_dqn.training.population import learner_spec

ROOT = Path(__file__).resolve().parent.parent
CASES = [("default", 1), ("paper", 1), ("paper", 6), ("paper", 12), ("paper", 24)]


def baseline_learner(commit: str) -> type:
    """The ``Learner`` class of ``src/lunar_dqn/core/learner.py`` at ``commit``, imported from git."""
    source = subprocess.run(["git", "show", f"{commit}:src/lunar_dqn/core/learner.py"], cwd=ROOT, check=True,
                            capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / "baseline_learner.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("baseline_learner", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.Learner


def batches(k: int, size: int, count: int) -> list[dict[str, torch.Tensor]]:
    """``count`` random LunarLander-shaped batches ``(K, B, ...)``."""
    gen = torch.Generator().manual_seed(0)
    return [{"obs": torch.randn(k, size, 8, generator=gen), "next_obs": torch.randn(k, size, 8, generator=gen),
             "action": torch.randint(0, 4, (k, size), generator=gen), "reward": torch.randn(k, size, generator=gen),
             "done": (torch.rand(k, size, generator=gen) < 0.05).float()} for _ in range(count)]


def per_step_us(learner, data: list[dict[str, torch.Tensor]], steps: int, per_call: int) -> float:
    """Mean µs per gradient step over ``steps`` steps (after a few unmeasured ones), taken as the
    training loop takes them: ``per_call`` steps (the preset's ``gradient_steps``) per
    ``Learner.learn`` call, or one ``Learner.step`` after another where the learner has no
    ``learn`` (the baseline)."""
    k = data[0]["obs"].shape[0]
    calls = []
    for i in range(0, len(data), per_call):
        group = data[i:i + per_call]
        calls.append({name: torch.stack([b[name] for b in group]) for name in group[0]})
    mask = np.ones((per_call, k), dtype=bool)

    def run(count: int) -> None:
        for i in range(count):
            batches = calls[i % len(calls)]
            if hasattr(learner, "learn"):
                learner.learn(batches, mask)
            else:
                for g in range(per_call):
                    learner.step({name: value[g] for name, value in batches.items()}, mask[0])

    run(3)
    count = max(steps // per_call, 5)
    began = time.perf_counter()
    run(count)
    return (time.perf_counter() - began) / (count * per_call) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="e4f4e36", help="git commit whose eager learner is the baseline")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=200, help="gradient steps per measurement")
    parser.add_argument("--no-docs", action="store_true", help="print only")
    args = parser.parse_args()
    runtime.apply_threads()
    old_learner = baseline_learner(args.baseline)
    lines = []
    with flush_denormals():
        for preset, k in CASES:
            config = lunar_dqn.make_config(preset)
            configs = [config.replace(seed=i) for i in range(k)]
            layout = Layout((8, *config.hidden_sizes, 4))
            data = batches(k, config.batch_size, 8)
            per_call = config.gradient_steps
            began = time.monotonic()
            compiled = Learner(layout, learner_spec(configs), step_fn=compiling.step_function(True))
            compiled.warm_up({name: torch.stack([b[name] for b in data[:per_call]]) for name in data[0]})
            build_s = time.monotonic() - began
            learners = {"baseline": old_learner(layout, configs), "eager": Learner(layout, learner_spec(configs)),
                        "compiled": compiled}
            times: dict[str, list[float]] = {name: [] for name in learners}
            for _ in range(args.rounds):
                for name, learner in learners.items():
                    times[name].append(per_step_us(learner, data, max(args.steps // k, 20), per_call))
            med = {name: float(np.median(t)) for name, t in times.items()}
            lines.append(f"| {preset} | {k} | {config.batch_size} × {per_call} | {med['baseline']:,.0f} | "
                         f"{med['eager']:,.0f} | "
                         f"{med['compiled']:,.0f} | {med['baseline'] / med['compiled']:.2f}x | "
                         f"{med['baseline'] / med['eager']:.2f}x | {build_s:.1f} s |")
            print(lines[-1], flush=True)
    block = (f"## Learner step, eager and compiled ({date.today().isoformat()})\n\n"
             f"Command: `{command_line()}`  \n"
             f"Machine: {platform.machine()}, {torch.get_num_threads()} thread, torch {torch.__version__}; "
             f"baseline = `Learner.step` at commit {args.baseline}, called once per gradient step; eager and "
             f"compiled = today's `Learner.learn`, one call per learning phase (the preset's gradient_steps); "
             f"µs per gradient step, median of {args.rounds} alternating rounds.\n\n"
             "| preset | K | batch × steps per call | baseline µs/step | eager µs/step | compiled µs/step | "
             "compiled speed-up | "
             "eager speed-up | build (warm-up) |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n"
             + "\n".join(lines) + "\n")
    publish(block, write=not args.no_docs)


if __name__ == "__main__":
    sys.exit(main())
