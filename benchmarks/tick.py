"""Where a training tick's microseconds go: µs per tick split into the env, acting, storing,
sampling, the gradient step and bookkeeping, at K = 1 and K = 12 for `default` and `paper`,
for a base commit ("before", run from a temporary git worktree) and this tree ("after"), in one
run. Appends the table, its command, commit, CPU and load to docs/benchmarks.md.

    python benchmarks/tick.py                  # before = b6924f2, 2,000 timed ticks each
    python benchmarks/tick.py --quick          # 400 timed ticks each: noisy, for a loaded machine
    python benchmarks/tick.py --base-tree /tmp/tick-base   # a checkout of the base to use as is

Each measurement runs in a fresh process with that tree's ``src`` first on the path: a Trainer
is built as ``train`` builds it (the preset's compile setting; its build is not timed), ticks
until learning runs, then ``--ticks`` ticks are timed. The parts are the exclusive time of the
functions that do them, found by name in either tree (a timing wrapper around each, about 1 µs
a call, is counted in its part): env = ``TrainEnvs.step``; acting = the greedy forward, ε and the
exploration streams; storing = n-step storing and ``ReplayMemory.add``; sampling = the replay
stream, slot indices and the batch gather; the gradient step = ``Learner.learn``; bookkeeping =
the rest of ``Trainer._tick`` (episode ends, syncs, budget and evaluation tests).
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import subprocess
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

from _report import ROOT, command_line, machine, publish

PARTS = ("env", "acting", "storing", "sampling", "gradient step")
BASE = "b6924f2"  # main before the tick work (issue 18)


# ----------------------------------------------------------------------------------------------
# the child: one (tree, preset, K) measurement, printed as JSON

def _trainer_module():
    """The module of ``Trainer`` in the tree measured: ``lunar_dqn.training.trainer``, or ``lunar_dqn.apps.train``
    before the loop had a module of its own (the package's ``train`` is the function)."""
    import importlib

    try:
        return importlib.import_module("lunar_dqn.training.trainer")
    except ModuleNotFoundError:
        return importlib.import_module("lunar_dqn.apps.train")


def _instrument(totals: dict[str, float]) -> None:
    """Wrap the functions of each part (those that exist in this tree) with exclusive timers."""

    from lunar_dqn.core import envs, exploration, learner, memory, rng

    train = _trainer_module()

    stack: list[float] = []  # time spent in wrapped children of each open call

    def timed(part, fn):
        def wrapper(*args, **kwargs):
            name = part(args) if callable(part) else part
            began = time.perf_counter()
            stack.append(0.0)
            try:
                return fn(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - began
                inner = stack.pop()
                totals[name] = totals.get(name, 0.0) + elapsed - inner
                if stack:
                    stack[-1] += elapsed
        return wrapper

    def stream_part(stream: int) -> str:
        return "sampling" if stream == rng.REPLAY else "acting"

    targets = [(envs.TrainEnvs, "step", "env"), (train.Trainer, "_greedy", "acting"),
               (learner.Learner, "q_values", "acting"), (exploration.EpsilonSchedule, "__call__", "acting"),
               (train.Trainer, "_store_n_step", "storing"), (memory.ReplayMemory, "add", "storing"),
               (memory.ReplayMemory, "sample_indices", "sampling"), (memory.ReplayMemory, "indices", "sampling"),
               (memory.ReplayMemory, "sample", "sampling"), (learner.Learner, "learn", "gradient step"),
               (train.Trainer, "_tick", "tick")]
    for owner, name, part in targets:
        if name in vars(owner):
            setattr(owner, name, timed(part, vars(owner)[name]))
    if hasattr(rng, "Block"):  # after: the streams are read in blocks
        rng.Block.__call__ = timed(lambda args: stream_part(args[0].stream), rng.Block.__call__)
    for name, at in (("uniform", 1), ("integers", 2)):  # before: one call per use (stream = args[at])
        setattr(rng, name, timed(lambda args, at=at: stream_part(args[at]), getattr(rng, name)))


def child(preset: str, k: int, warm: int, ticks: int) -> dict[str, float]:
    import torch

    import lunar_dqn
    from lunar_dqn.core.devices import flush_denormals
    from lunar_dqn.io import rundir
    Trainer = _trainer_module().Trainer  # noqa: N806

    torch.set_num_threads(1)
    base = lunar_dqn.make_config(preset)
    config = base.replace(env_steps=None, episodes=10**6, learning_starts=base.batch_size, eval_every=0,
                          checkpoint_every=0)
    configs = [config.replace(seed=config.seed + i) for i in range(k)]
    run = Path(tempfile.mkdtemp()) / "run"
    run.mkdir()  # the caller takes the run directory
    trainer = Trainer(configs, run, fresh=True)
    try:  # today's tree: the logs are one part, opened by the loop, which this skips
        from lunar_dqn.io.run_logs import RunLogs

        trainer.logs = RunLogs(run, k)
        trainer.logs.open_events(purge_step=None)
    except ModuleNotFoundError:  # the base tree: the trainer's own attributes
        from torch.utils.tensorboard import SummaryWriter

        trainer.episode_log = rundir.CsvLog(run / rundir.EPISODES, rundir.EPISODE_COLUMNS)
        trainer.eval_log = rundir.CsvLog(run / rundir.EVALUATIONS, rundir.EVALUATION_COLUMNS)
        trainer.writer = SummaryWriter(str(run))
    if hasattr(trainer, "num_envs"):  # today's tree: every env of every agent, at its next episode
        for slot in range(k * trainer.num_envs):
            trainer.envs.start(slot)
    else:
        for i in range(k):
            trainer.envs.start(i, 0)
    if hasattr(trainer, "clock"):  # today's tree: the run's clock, which the loop starts
        trainer.clock.start(0)
    # the base tree's tick takes the loop's start time, today's reads the trainer's clock; looked up
    # at each call, so that the timing wrapper _instrument puts on Trainer._tick is the one called
    started = (0.0,) if "started" in inspect.signature(trainer._tick).parameters else ()

    def tick() -> None:
        trainer._tick(*started)
    totals: dict[str, float] = {}
    with flush_denormals():
        for _ in range(warm):
            tick()
        _instrument(totals)
        for _ in range(ticks):
            tick()
    per = {name: 1e6 * value / ticks for name, value in totals.items()}
    per["bookkeeping"] = per.pop("tick", 0.0)  # the tick's own exclusive time
    per["total"] = sum(per.values())
    per["compiled"] = float(trainer.compiled)
    return per


# ----------------------------------------------------------------------------------------------
# the parent

def measure(tree: Path, preset: str, k: int, warm: int, ticks: int) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, __file__, "--child", preset, str(k), str(warm), str(ticks)],
                         capture_output=True, text=True, env=env, cwd=tree, check=False)
    if out.returncode:
        raise SystemExit(f"the measurement {preset} K={k} in {tree} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default=BASE, help="the commit measured as 'before'")
    parser.add_argument("--base-tree", type=Path, default=None,
                        help="a checkout of --base to use as is (default: a temporary git worktree)")
    parser.add_argument("--presets", nargs="+", default=["default", "paper"])
    parser.add_argument("--k", nargs="+", type=int, default=[1, 12])
    parser.add_argument("--ticks", type=int, default=2000, help="timed ticks per measurement")
    parser.add_argument("--quick", action="store_true", help="400 timed ticks per measurement")
    parser.add_argument("--no-docs", action="store_true")
    parser.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        preset, k, warm, ticks = args.child
        print(json.dumps(child(preset, int(k), int(warm), int(ticks))))
        return
    ticks = 400 if args.quick else args.ticks
    warm = 300  # past learning_starts (one batch), so every tick measured can learn
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        before = args.base_tree or Path(tmp) / "before"
        if args.base_tree is None:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(before), args.base],
                           check=True, capture_output=True)
        try:
            lines = ["| preset | K | code | step | tick µs | env | acting | storing | sampling | gradient step | "
                     "bookkeeping | outside the step |", "| --- | --- | --- | --- | " + "--- | " * 8]
            for preset in args.presets:
                for k in args.k:
                    for label, tree in (("before", before), ("after", ROOT)):
                        r = measure(tree, preset, k, warm, ticks)
                        parts = [r.get(p, 0.0) for p in (*PARTS, "bookkeeping")]
                        step = "compiled" if r["compiled"] else "eager"
                        lines.append(f"| {preset} | {k} | {label} | {step} | {r['total']:,.0f} | "
                                     + " | ".join(f"{v:,.0f}" for v in parts)
                                     + f" | {r['total'] - r.get('gradient step', 0.0):,.0f} |")
                        print(lines[-1], flush=True)
        finally:
            if args.base_tree is None:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(before)],
                               check=False, capture_output=True)
    load_after = os.getloadavg()

    block = "\n".join([
        f"## Tick: where a training tick's microseconds go ({date.today().isoformat()})", "",
        f"Command: `{command_line()}`  ",
        f"Machine: {machine()}, one thread; "
        f"'before' is commit `{args.base}`, 'after' this tree; {ticks} ticks timed per row after {warm}, "
        "each in a fresh process; µs per tick (one env step per agent), the gradient step as the "
        "preset has it (default: 4 gradient steps every 4 ticks; paper: 1 a tick), compiled or eager as "
        "the preset's `compile` resolved here. Load average (1, 5, 15 min) before: "
        f"{', '.join(f'{x:.2f}' for x in load_before)}; after: {', '.join(f'{x:.2f}' for x in load_after)}.",
        "", *lines, "", ""])
    publish(block, not args.no_docs)


if __name__ == "__main__":
    main()
