"""Time to a solved lander, side by side: lunar-dqn's `default` preset and Stable-Baselines3's DQN
with the RL Zoo's LunarLander hyperparameters, on the same seeds, measured the same way: a greedy
evaluation every 10k env steps over 100 episodes on seeds no training uses; the training seconds
(evaluations excluded) and env steps until the first evaluation mean >= 200; the final test over
trials x 100 greedy episodes on the test seeds. SB3 is installed by this script into its own
virtual environment (never a dependency of lunar-dqn). Appends the table to docs/benchmarks.md.

    python benchmarks/time_to_solve.py --seeds 5
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from datetime import date
from pathlib import Path

import numpy as np
import torch
from _report import command_line, publish

import lunar_dqn
from lunar_dqn import rng
from lunar_dqn.evaluate import test_seeds
from lunar_dqn.stats import bootstrap_ci, iqm

SB3_VENV = Path(tempfile.gettempdir()) / "lunar-dqn-bench-sb3-venv"

# RL Zoo hyperparams/dqn.yml, LunarLander (see shared FACTS): 1e5 steps.
SB3_WORKER = r'''
import json, sys, time
import numpy as np, torch, gymnasium as gym
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback
torch.set_num_threads(1)
seed, steps, eval_every, eval_seeds, test_seeds = json.loads(sys.argv[1])

def greedy(model, seeds):
    env = gym.make("LunarLander-v3")
    out = []
    for s in seeds:
        obs, _ = env.reset(seed=int(s)); done, total = False, 0.0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(int(action)); total += float(r); done = term or trunc
        out.append(total)
    return out

class Eval(BaseCallback):
    def __init__(self):
        super().__init__(); self.eval_s = 0.0; self.first = None; self.start = time.monotonic(); self.curve = []
    def _on_step(self):
        if self.num_timesteps % eval_every == 0:
            t = time.monotonic()
            mean = float(np.mean(greedy(self.model, eval_seeds)))
            self.eval_s += time.monotonic() - t
            self.curve.append((self.num_timesteps, mean))
            if mean >= 200 and self.first is None:
                self.first = (self.num_timesteps, time.monotonic() - self.start - self.eval_s)
        return True

env = gym.make("LunarLander-v3")
model = DQN("MlpPolicy", env, learning_rate=6.3e-4, batch_size=128, buffer_size=50_000, learning_starts=0,
            gamma=0.99, target_update_interval=250, train_freq=4, gradient_steps=-1, exploration_fraction=0.12,
            exploration_final_eps=0.1, policy_kwargs=dict(net_arch=[256, 256]), seed=seed, device="cpu", verbose=0)
cb = Eval()
model.learn(total_timesteps=steps, callback=cb)
train_s = time.monotonic() - cb.start - cb.eval_s
test = greedy(model, test_seeds)
print(json.dumps({"first": cb.first, "train_s": train_s, "test_mean": float(np.mean(test)), "curve": cb.curve}))
'''


def ensure_sb3() -> Path:
    """A virtual environment with SB3 (torch pinned as for the project), made once and reused."""
    python = SB3_VENV / "bin" / "python"
    if not python.exists():
        subprocess.run([sys.executable, "-m", "venv", str(SB3_VENV)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "--quiet", "torch==2.13.0", "stable-baselines3==2.*",
                        "gymnasium[box2d]>=1.1,<2"], check=True)
    return python


def run_sb3(python: Path, seed: int, steps: int, eval_every: int, trials: int) -> dict:
    eval_seeds = (rng.EVAL_SEED_BASE + np.arange(100)).tolist()
    tests = test_seeds(trials, 100).reshape(-1).tolist()
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as handle:
        handle.write(SB3_WORKER)
    out = subprocess.run([str(python), handle.name, json.dumps([seed, steps, eval_every, eval_seeds, tests])],
                         capture_output=True, text=True, check=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    os.unlink(handle.name)
    return json.loads(out.stdout.strip().splitlines()[-1])


def run_ours(seed: int, eval_every: int, trials: int) -> dict:
    """One agent alone (K = 1) with the default preset as shipped (its own budget), as a user
    training one lander would."""
    config = lunar_dqn.make_config("default", overrides={"eval_every": eval_every, "seed": seed,
                                                         "eval_episodes": 100, "test_trials": trials})
    with tempfile.TemporaryDirectory() as tmp:
        result = lunar_dqn.train(config, Path(tmp) / "run")
        rows = (Path(tmp) / "run" / "evaluations.csv").read_text().splitlines()[1:]
    first = None
    for row in rows:
        _, env_steps, _, mean, _, _, wall, eval_s = row.split(",")
        if float(mean) >= 200:
            first = (int(env_steps), float(wall) - float(eval_s))
            break
    test = result.tests[0]
    return {"first": first, "test_mean": test["mean"] if test else float("nan")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=100_000, help="SB3's budget (the RL Zoo's: 100k)")
    parser.add_argument("--eval-every", type=int, default=10_000)
    parser.add_argument("--trials", type=int, default=10, help="test trials of 100 episodes (default 10)")
    parser.add_argument("--no-docs", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    python = ensure_sb3()
    ours, theirs = [], []
    for s in range(args.seeds):  # alternating, so a change in the machine's load hits both alike
        ours.append(run_ours(s, args.eval_every, args.trials))
        theirs.append(run_sb3(python, s, args.steps, args.eval_every, args.trials))
        print(f"seed {s}: lunar-dqn {ours[-1]}, SB3 {theirs[-1]}", flush=True)
    lines = ["| seed | lunar-dqn: steps to >= 200 | training s | test mean | SB3: steps to >= 200 | training s | "
             "test mean |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for s, (a, b) in enumerate(zip(ours, theirs, strict=True)):
        def cell(r: dict) -> str:
            return f"{r['first'][0]} | {r['first'][1]:.0f}" if r["first"] else "never | -"
        lines.append(f"| {s} | {cell(a)} | {a['test_mean']:.1f} | {cell(b)} | {b['test_mean']:.1f} |")
    ours_t = [r["first"][1] for r in ours if r["first"]]
    sb3_t = [r["first"][1] for r in theirs if r["first"]]
    a_means, b_means = np.array([r["test_mean"] for r in ours]), np.array([r["test_mean"] for r in theirs])
    summary = [
        f"Seeds solved (an evaluation >= 200 within the budget: lunar-dqn's default "
        f"{lunar_dqn.make_config('default').env_steps} steps, SB3's zoo {args.steps}): lunar-dqn "
        f"{len(ours_t)}/{args.seeds}, SB3 {len(sb3_t)}/{args.seeds}.",
        f"Median training seconds to solve, solved seeds only: lunar-dqn "
        f"{np.median(ours_t) if ours_t else float('nan'):.0f} s, SB3 "
        f"{np.median(sb3_t) if sb3_t else float('nan'):.0f} s (each seed trained alone, one at a time); "
        f"ratio SB3 / lunar-dqn "
        f"{(np.median(sb3_t) / np.median(ours_t)) if ours_t and sb3_t else float('nan'):.1f}x.",
        f"Final test at the end of each budget ({args.trials} x 100 greedy episodes, epsilon 0, unseen seeds; "
        f"lunar-dqn tests its best-evaluated weights, SB3 its last), IQM [95% bootstrap CI]: "
        f"lunar-dqn {iqm(a_means):.1f} {[round(x, 1) for x in bootstrap_ci(a_means)]}, "
        f"SB3 {iqm(b_means):.1f} {[round(x, 1) for x in bootstrap_ci(b_means)]}.",
    ]
    cmd = command_line()
    block = "\n".join([f"## Time to solve: lunar-dqn default vs SB3 DQN (RL Zoo hyperparameters) "
                       f"({date.today().isoformat()})", "", f"Command: `{cmd}`  ",
                       f"Machine: {platform.machine()}, {os.cpu_count()} cores, torch {torch.__version__}, one thread "
                       "each.", "", *lines, "", *summary, "", ""])
    publish(block, not args.no_docs)


if __name__ == "__main__":
    main()
