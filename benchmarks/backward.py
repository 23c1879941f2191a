"""The learner's hand-written backward pass and its two Adams (PyTorch's fused kernel eager, a
formula compiled) against autograd on the same batched layers: µs per training tick, side by side
in one run, for the shipped presets at K = 1 and K = 12, eager and compiled (``torch.compile``).

A tick here is what the trainer does when it learns: one ``Learner.learn`` call of the preset's
``gradient_steps`` steps on sampled batches (default 3, paper 1, strong 4; strong learns on one
tick in 4). Three steps, the same learner around each: ``hand`` = this tree's
:func:`lunar_dqn.core.learner.gradient_steps`; ``autograd`` = the same step with the gradient by
autograd (defined here: ``torch.autograd.grad`` eager, ``torch.func.grad`` compiled) and one Adam
formula for both paths (the learner's compiled one); ``autograd, fused Adam`` = autograd's gradient
with the learner's own Adam (eager only: compiled, the learner's Adam is that formula already).
They are timed in alternating rounds on the same batches, so the machine's load falls on all
alike; a figure is the median over rounds, hand's speed-up (the other's time / hand's) the
median of the rounds' ratios. Appends the table to docs/benchmarks.md.

    taskset -c 0 nice -n 5 python benchmarks/backward.py
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from datetime import date

import numpy as np
import torch
from _report import command_line, machine, publish
from torch.utils._pytree import tree_leaves

import lunar_dqn
from lunar_dqn.core import runtime
from lunar_dqn.core.devices import flush_denormals
from lunar_dqn.core.learner import (
    Learner,
    Rules,
    StepFn,
    _loss_and_slope,
    adam_formula,
    apply_gradient,
    fused_adam,
    gradient_steps,
    td_target,
)
from lunar_dqn.core.networks import Layout
from lunar_dqn.training import compiling
from lunar_dqn.training.population import layout_of, learner_spec

PRESETS = ("default", "paper", "strong")
POPULATIONS = (1, 12)


def _summed_loss(layers: list[tuple[torch.Tensor, ...]], layout: Layout, batch: dict[str, torch.Tensor],
                 y: torch.Tensor, kind: str) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
    """Σ_k loss_k of the K agents' ``layers`` (views of θ, :meth:`Layout.unpack`), whose gradient
    is each agent's own (they share no weight); with the losses ``(K,)`` and TD errors ``(K, B)``."""
    q = layout.forward(layers, batch["obs"])
    error = q.gather(2, batch["action"].unsqueeze(2)).squeeze(2) - y
    loss = _loss_and_slope(error, kind, batch.get("weight"))[0]
    return loss.sum(), (loss, error)


def autograd_gradient(layout: Layout, theta: torch.Tensor, batch: dict[str, torch.Tensor], y: torch.Tensor,
                      kind: str) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The gradient ``(K, P)`` of each agent's loss by autograd, with the losses ``(K,)`` and TD
    errors ``(K, B)``: the layers' views of θ are the leaves (a leaf θ would add one
    zero-filled ``(K, P)`` slice-backward per view), their gradients concatenated in θ's order.
    Compiled by ``torch.func.grad`` (``torch.autograd.grad`` does not trace into one graph),
    eager by ``torch.autograd.grad`` (``torch.func.grad`` eager costs 2-4x more here)."""
    layers = layout.unpack(theta)
    if torch.compiler.is_compiling():
        grads, (loss, error) = torch.func.grad(_summed_loss, has_aux=True)(layers, layout, batch, y, kind)
    else:
        with torch.enable_grad():
            leaves = [tuple(t.detach().requires_grad_() for t in layer) for layer in layers]
            total, (loss, error) = _summed_loss(leaves, layout, batch, y, kind)
            grads = torch.autograd.grad(total, tree_leaves(leaves))
        loss, error = loss.detach(), error.detach()
    return torch.cat([g.flatten(1) for g in tree_leaves(grads)], dim=1), loss, error


def autograd_step(rules: Rules, state: dict[str, torch.Tensor], hyper: dict[str, torch.Tensor],
                  batch: dict[str, torch.Tensor], mask: torch.Tensor, adam: Callable) -> tuple[torch.Tensor, ...]:
    """:func:`lunar_dqn.core.learner.gradient_step` with the gradient by autograd and Adam by ``adam``."""
    layout, theta = rules.layout, state["theta"]
    y = td_target(rules, state, hyper, batch, layout.unpack(theta))
    grad, loss, error = autograd_gradient(layout, theta, batch, y, rules.loss)
    stepping = apply_gradient(rules, state, hyper, grad, loss, mask, adam)
    return torch.where(stepping, loss, torch.nan), error


def autograd_steps(adam: Callable) -> StepFn:
    """G autograd steps in a row, as :func:`lunar_dqn.core.learner.gradient_steps` takes them."""
    def steps(rules: Rules, state: dict[str, torch.Tensor], hyper: dict[str, torch.Tensor],
              batches: dict[str, torch.Tensor], mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = [autograd_step(rules, state, hyper, {name: value[g] for name, value in batches.items()}, mask[g], adam)
               for g in range(mask.shape[0])]
        return torch.stack([loss for loss, _ in out]), torch.stack([error for _, error in out])
    return steps


def batches(k: int, config: lunar_dqn.Config, count: int) -> list[dict[str, torch.Tensor]]:
    """``count`` random LunarLander-shaped ticks of batches ``(G, K, B, ...)`` (G = the config's
    ``gradient_steps``; with n-step returns a ``horizon`` too), as the replay memory gives them."""
    gen = torch.Generator().manual_seed(0)
    shape = (config.gradient_steps, k, config.batch_size)
    out = []
    for _ in range(count):
        batch = {"obs": torch.randn(*shape, 8, generator=gen), "action": torch.randint(0, 4, shape, generator=gen),
                 "reward": torch.randn(shape, generator=gen), "next_obs": torch.randn(*shape, 8, generator=gen),
                 "done": (torch.rand(shape, generator=gen) < 0.05).float()}
        if config.n_step > 1:
            batch["horizon"] = torch.full(shape, float(config.n_step))
        out.append(batch)
    return out


def per_tick_us(learner, data: list[dict[str, torch.Tensor]], ticks: int) -> float:
    """Mean µs per ``Learner.learn`` call over ``ticks`` calls (after 3 unmeasured ones)."""
    mask = np.ones(data[0]["reward"].shape[:2], dtype=bool)
    for i in range(3):
        learner.learn(data[i % len(data)], mask)
    began = time.perf_counter()
    for i in range(ticks):
        learner.learn(data[i % len(data)], mask)
    return (time.perf_counter() - began) / ticks * 1e6


def step_functions(compiled: bool) -> dict[str, StepFn]:
    """The steps compared, by name: eager, or each through ``torch.compile`` as the learner's is."""
    steps = {"hand": gradient_steps, "autograd": autograd_steps(adam_formula)}
    if not compiled:
        steps["autograd, fused Adam"] = autograd_steps(fused_adam)
        return steps
    compiling.compiled_step()  # inductor's settings, as training sets them
    return {name: torch.compile(step, dynamic=False, fullgraph=True) for name, step in steps.items()}


def measure(preset: str, k: int, compiled: bool, rounds: int, seconds: float) -> str:
    """One table row: median µs per tick of each step and hand's speed-up over the others."""
    config = lunar_dqn.make_config(preset)
    configs = [config.replace(seed=i) for i in range(k)]
    layout = layout_of([config], 8, 4)
    data = batches(k, config, 8)
    spec = learner_spec(configs)
    learners = {name: Learner(layout, spec, step_fn=step) for name, step in step_functions(compiled).items()}
    began = time.monotonic()
    for learner in learners.values():
        learner.warm_up(data[0])
    build_s = time.monotonic() - began
    ticks = max(int(seconds * 1e6 / per_tick_us(learners["hand"], data, 5)), 10)
    times: dict[str, list[float]] = {name: [] for name in learners}
    for _ in range(rounds):
        for name, learner in learners.items():
            times[name].append(per_tick_us(learner, data, ticks))
    hand = np.array(times["hand"])
    cells = [f"{np.median(hand):,.0f}"]
    for name in ("autograd", "autograd, fused Adam"):
        if name not in times:
            cells += ["—", "—", "—"]
            continue
        speed_up = np.array(times[name]) / hand  # per round
        same = "yes" if torch.equal(learners[name].theta, learners["hand"].theta) else "no"
        cells += [f"{np.median(times[name]):,.0f}",
                  f"{np.median(speed_up):.2f}x ({speed_up.min():.2f}-{speed_up.max():.2f})", same]
    return (f"| {preset} | {k} | {'compiled' if compiled else 'eager'} | {config.gradient_steps} | "
            f"{' | '.join(cells)} | {build_s:.0f} s |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--seconds", type=float, default=0.4, help="about how long one measurement runs")
    parser.add_argument("--presets", nargs="+", default=list(PRESETS))
    parser.add_argument("--no-docs", action="store_true", help="print only")
    args = parser.parse_args()
    runtime.apply_threads()
    lines = []
    with flush_denormals():
        for preset in args.presets:
            for k in POPULATIONS:
                for compiled in (False, True):
                    lines.append(measure(preset, k, compiled, args.rounds, args.seconds))
                    print(lines[-1], flush=True)
    block = (f"## Backward pass: hand-written against autograd ({date.today().isoformat()})\n\n"
             f"Command: `{command_line()}`  \n"
             f"Machine: {machine()}, {torch.get_num_threads()} thread. hand = the learner's step (backward "
             "written out; Adam by PyTorch's fused kernel eager, a formula compiled); autograd = the same step "
             "with the gradient by autograd (`torch.autograd.grad` eager, `torch.func.grad` compiled) and the "
             "formula Adam on both paths; autograd, fused Adam = autograd's gradient, the learner's Adams. "
             "µs per tick = one `Learner.learn` call of the preset's gradient steps, median of "
             f"{args.rounds} alternating rounds; hand's speed-up = the other's time / hand's (above 1: hand "
             "is faster), the median of the rounds' ratios (their range); same θ = the weights after all the "
             "rounds' ticks (the same batches in the same order) equal hand's bit for bit.\n\n"
             "| preset | K | step | steps per tick | hand µs/tick | autograd µs/tick | hand's speed-up | same θ | "
             "autograd, fused Adam µs/tick | hand's speed-up | same θ | builds |\n"
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n"
             + "\n".join(lines) + "\n")
    publish(block, write=not args.no_docs)


if __name__ == "__main__":
    sys.exit(main())
