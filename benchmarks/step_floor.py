"""The gradient step against its arithmetic floor: µs per step of each preset (``default`` and
``paper``, K = 1 and 12, eager and compiled) beside the floor, the FLOPs of one step divided by
the GFLOP/s that the step's own ``torch.bmm``/``baddbmm`` shapes reach here, measured in the same
run. Appends the table, its command, the CPU and the load average to docs/benchmarks.md.

    python benchmarks/step_floor.py                 # 5 alternating rounds of 200 steps
    python benchmarks/step_floor.py --rounds 3 --no-docs

FLOPs (:func:`step_flops`, per agent; a multiply-add counts 2, any other elementwise operation 1):
the forward passes (online on s; on s′ the bootstrap network, and the online one too under double
DQN), the written-out backward (∂W, ∂b, ∂x through each ReLU), the gradient norm and clip, and
Adam. The TD target and loss (a few operations on B × A values) are left out: under 0.1 %.
The floor divides all of them by the matmuls' rate, so it is the time the step would take if
every FLOP ran as fast as its matmuls do; the elementwise share is in the table.
Each round times the eager step, the compiled step and each matmul shape alone (a loop of
``torch.baddbmm``/``torch.bmm`` calls on tensors laid out as the step lays them out), so the
machine's load falls on all alike; each figure is the median over rounds.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass
from datetime import date

import numpy as np
import torch
from _report import command_line, machine, publish
from learner_step import batches, per_step_us

import lunar_dqn
from lunar_dqn.core import runtime
from lunar_dqn.core.devices import flush_denormals
from lunar_dqn.core.learner import Learner
from lunar_dqn.core.networks import Layout
from lunar_dqn.training import compiling
from lunar_dqn.training.population import learner_spec

CASES = [("default", 1), ("default", 12), ("paper", 1), ("paper", 12)]
# elementwise FLOPs per weight after the backward: the gradient norm (square, add) and the clip
# (multiply): 3; Adam as PyTorch's fused kernel has it: m (lerp: 3), v (β2·v + (1−β2)·g²: 4),
# the denominator (√v / √(1−β2ᵗ) + ε: 3), the update (θ − step·m / denom: 3): 13
CLIP_FLOPS_PER_WEIGHT = 3
ADAM_FLOPS_PER_WEIGHT = 13


@dataclass(frozen=True)
class Matmul:
    """One matmul shape of the step: ``count`` products of (B × inner) by (inner × out) per
    agent; ``kind`` is how the step calls it ("forward": ``baddbmm`` with a bias; "grad_w":
    xᵀ·∂z; "grad_x": ∂z·Wᵀ)."""

    kind: str
    rows: int
    inner: int
    cols: int
    count: int

    @property
    def flops(self) -> int:
        """Per agent, all ``count`` calls (the forward's bias add counted in its 2·B·in·out)."""
        return 2 * self.rows * self.inner * self.cols * self.count


def forward_passes(double_dqn: bool) -> int:
    """Forward passes of one step: online on s, the bootstrap net on s′, online on s′ (double DQN)."""
    return 3 if double_dqn else 2


def step_matmuls(sizes: tuple[int, ...], batch: int, double_dqn: bool) -> list[Matmul]:
    """Every matmul of one gradient step (:func:`lunar_dqn.core.learner.gradient_step`) for a network of
    layer ``sizes`` (obs_dim, *hidden, n_actions) and batch size ``batch``."""
    passes = forward_passes(double_dqn)
    layers = list(zip(sizes[:-1], sizes[1:], strict=True))
    out = [Matmul("forward", batch, fi, fo, passes) for fi, fo in layers]
    out += [Matmul("grad_w", fi, batch, fo, 1) for fi, fo in layers]                 # xᵀ (in × B) · ∂z (B × out)
    out += [Matmul("grad_x", batch, fo, fi, 1) for fi, fo in layers[1:]]           # ∂z (B × out) · Wᵀ (out × in)
    return out


def step_flops(sizes: tuple[int, ...], batch: int, double_dqn: bool) -> dict[str, int]:
    """FLOPs of one gradient step per agent: ``matmul`` (every ``bmm``/``baddbmm``) and
    ``elementwise`` (the hidden ReLUs of each forward pass; in the backward ∂b = Σ_B ∂z and the
    ReLU mask, a compare and a multiply, on each ∂x; the norm, clip and Adam on each weight)."""
    layers = list(zip(sizes[:-1], sizes[1:], strict=True))
    weights = sum(fi * fo + fo for fi, fo in layers)
    relu = batch * sum(fo for _, fo in layers[:-1])
    backward = batch * sum(fo for _, fo in layers) + 2 * batch * sum(fi for fi, _ in layers[1:])
    elementwise = (forward_passes(double_dqn) * relu + backward
                   + (CLIP_FLOPS_PER_WEIGHT + ADAM_FLOPS_PER_WEIGHT) * weights)
    return {"matmul": sum(m.flops for m in step_matmuls(sizes, batch, double_dqn)), "elementwise": elementwise}


def matmul_us(shape: Matmul, k: int, reps: int) -> float:
    """µs for all ``shape.count`` calls of one step at K agents: ``reps`` calls timed in a loop."""
    gen = torch.Generator().manual_seed(0)
    rows, inner, cols = shape.rows, shape.inner, shape.cols
    if shape.kind == "forward":  # x (K, B, in) · W, a view of theta (K, in, out), plus b (K, 1, out)
        weight = torch.randn(k, inner * cols + cols, generator=gen)
        a, b = torch.randn(k, rows, inner, generator=gen), weight[:, :inner * cols].view(k, inner, cols)
        bias = weight[:, inner * cols:].view(k, 1, cols)

        def call():
            return torch.baddbmm(bias, a, b)
    elif shape.kind == "grad_w":  # x (K, B, in) transposed · ∂z (K, B, out)
        a, b = torch.randn(k, inner, rows, generator=gen).transpose(1, 2), torch.randn(k, inner, cols, generator=gen)

        def call():
            return torch.bmm(a, b)
    else:  # ∂z (K, B, out) · W (K, in, out) transposed
        a, b = torch.randn(k, rows, inner, generator=gen), torch.randn(k, cols, inner, generator=gen).transpose(1, 2)

        def call():
            return torch.bmm(a, b)
    for _ in range(5):
        call()
    began = time.perf_counter()
    for _ in range(reps):
        call()
    return (time.perf_counter() - began) / reps * 1e6 * shape.count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=200, help="gradient steps per measurement")
    parser.add_argument("--no-docs", action="store_true", help="print only")
    args = parser.parse_args()
    runtime.apply_threads()
    load_before = os.getloadavg()
    lines = ["| preset | K | batch × steps per call | MFLOP per step (matmul + elementwise) | "
             "bmm GFLOP/s | floor µs | eager µs | eager / floor | compiled µs | compiled / floor |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    with flush_denormals():
        for preset, k in CASES:
            config = lunar_dqn.make_config(preset)
            configs = [config.replace(seed=i) for i in range(k)]
            sizes = (8, *config.hidden_sizes, 4)
            layout = Layout(sizes)
            data = batches(k, config.batch_size, 8)
            if config.n_step > 1:
                for b in data:
                    b["horizon"] = torch.full_like(b["reward"], float(config.n_step))
            per_call = config.gradient_steps
            compiled = Learner(layout, learner_spec(configs), step_fn=compiling.step_function(True))
            compiled.warm_up({name: torch.stack([b[name] for b in data[:per_call]]) for name in data[0]})
            learners = {"eager": Learner(layout, learner_spec(configs)), "compiled": compiled}
            flops = step_flops(sizes, config.batch_size, config.double_dqn)
            total = k * (flops["matmul"] + flops["elementwise"])
            times: dict[str, list[float]] = {name: [] for name in (*learners, "bmm")}
            steps = max(args.steps // k, 20)
            for _ in range(args.rounds):
                for name, learner in learners.items():
                    times[name].append(per_step_us(learner, data, steps, per_call))
                times["bmm"].append(sum(matmul_us(m, k, steps) for m in step_matmuls(sizes, config.batch_size,
                                                                                   config.double_dqn)))
            med = {name: float(np.median(t)) for name, t in times.items()}
            rate = k * flops["matmul"] / med["bmm"] / 1e3  # GFLOP/s
            floor = total / rate / 1e3                        # µs
            lines.append(f"| {preset} | {k} | {config.batch_size} × {per_call} | {total / 1e6:.2f} "
                         f"({k * flops['matmul'] / 1e6:.2f} + {k * flops['elementwise'] / 1e6:.2f}) | {rate:.1f} | "
                         f"{floor:,.0f} | {med['eager']:,.0f} | {med['eager'] / floor:.2f}x | "
                         f"{med['compiled']:,.0f} | {med['compiled'] / floor:.2f}x |")
            print(lines[-1], flush=True)
    load_after = os.getloadavg()
    block = "\n".join([
        f"## Gradient step against its floor ({date.today().isoformat()})", "",
        f"Command: `{command_line()}`  ",
        f"Machine: {machine()}, "
        f"{torch.get_num_threads()} thread; µs per gradient step of `Learner.learn` (one call per learning "
        "phase, the preset's gradient_steps), eager and compiled; floor = the step's FLOPs (matmul + "
        "elementwise, all K agents; `benchmarks/step_floor.py` says what is counted) / the GFLOP/s its "
        "matmul shapes reach alone in a loop here; median of "
        f"{args.rounds} alternating rounds. Load average (1, 5, 15 min) before: "
        f"{', '.join(f'{x:.2f}' for x in load_before)}; after: {', '.join(f'{x:.2f}' for x in load_after)}.",
        "", *lines, "", ""])
    publish(block, write=not args.no_docs)


if __name__ == "__main__":
    sys.exit(main())
