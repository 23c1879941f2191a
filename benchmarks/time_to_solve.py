"""Time to a solved lander, side by side and measured the same way for every side: lunar-dqn's
`default` preset, Stable-Baselines3's DQN (PyTorch) and SBX's DQN (JAX, CPU) with the RL Zoo's
LunarLander hyperparameters, and Tianshou's DQN (PyTorch) with its own LunarLander example's
(``examples/box2d/lunarlander_dqn.py``: 16 envs, one gradient step per 16 env steps, n-step 4,
dueling 128-128; see ``TIANSHOU_WORKER``).

The protocol, the same for every side:

* the same env-step budget (``--steps``, default the Zoo's 100k; ours through
  ``env_steps``; a side's own count of env steps, all its envs together where it steps several),
  one thread, one process at a time (Tianshou's 16 training envs step in its one process,
  ``DummyVectorEnv``), the sides alternating seed by seed so that a change in the machine's load
  hits all alike;
* held-out seeds: agent seeds ``--seed-base`` + i (default 1000 + i); the default preset was tuned
  on seeds 0-2 (``benchmarks/tune_speed.py``) and earlier runs of this benchmark used seeds 0-4,
  so no choice ever saw these;
* a greedy evaluation every ``--eval-every`` env steps over ``--eval-episodes`` episodes on the
  evaluation seeds (``lunar_dqn.core.evaluate.eval_seeds``: no training draws them; a side that steps
  16 envs at a time evaluates at the first collect boundary at or past each multiple, and its
  budget may end up to 15 env steps past ``--steps``); the time to solve
  is the training seconds (evaluations and best-model saves excluded) until the first evaluation
  mean >= 200, and a seed that never gets there counts as its whole budget's training seconds
  (censored, marked "never"), so the median is over all seeds;
* the final test, ``--trials`` x 100 greedy episodes on the test seeds
  (``lunar_dqn.core.evaluate.test_seeds``, never used by any choice), of both the last weights and
  the weights of the best periodic evaluation (ours: ``keep_best``; the peers: a callback that
  saves the best model on the same evaluation seeds, as SB3's ``EvalCallback`` does).

The peers are installed by this script into their own virtual environments (``--venvs``), never
dependencies of lunar-dqn. Every table carries the commit and the machine's load: the CPU that
other processes used during each run (from /proc/stat, minus this process and its children).
The table replaces this script's older one in docs/benchmarks.md (``--docs`` for another file).

A whole run takes hours (every side trains 100k steps, then plays 2,000 test episodes, per seed),
so each finished seed is kept in a state file (``--state``; by default one per set of arguments
and package code under runs/time_to_solve/). Run the same command again after a stop and it goes
on with the next seed; the table, published once every seed is in, says which day and commit
each seed ran at and how fast the machine was at its start. ``--fresh`` starts over.

    python benchmarks/time_to_solve.py --seeds 5                      # lunar-dqn and SB3
    python benchmarks/time_to_solve.py --seeds 5 --peers sb3,sbx      # and SBX
    python benchmarks/time_to_solve.py --seeds 5 --peers sb3,sbx,tianshou   # and Tianshou
    python benchmarks/time_to_solve.py --seeds 1 --steps 3000 --eval-every 1000 --eval-episodes 3 \
        --trials 1 --peers sb3,sbx,tianshou --docs /tmp/smoke.md      # a smoke test of every column
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from datetime import date
from pathlib import Path

import numpy as np
import torch
from _report import _COMMIT_AT_START, ROOT, Load, command_line, machine, publish
from throughput import raw_env_steps_per_s

import lunar_dqn
from lunar_dqn.core.evaluate import eval_seeds, test_seeds
from lunar_dqn.core.stats import SOLVED_AT, bootstrap_ci, iqm
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint

TORCH = "torch==2.13.0"  # as the Makefile pins it: any other torch request pulls a CUDA build
GYM = "gymnasium[box2d]>=1.1,<2"
CANDIDATE = "lunar-dqn candidate"  # the side of --candidate
PEERS = {
    # name: (label, packages (torch first, alone), module the worker imports DQN from, the
    # distributions whose versions the table names)
    "sb3": ("SB3 DQN", [TORCH, "stable-baselines3==2.*", GYM], "stable_baselines3", ["stable_baselines3", "torch"]),
    "sbx": ("SBX DQN", [TORCH, "sbx-rl", "jax[cpu]", GYM], "sbx", ["stable_baselines3", "sbx-rl", "jax"]),
    "tianshou": ("Tianshou DQN", [TORCH, "tianshou==2.0.*", GYM], "tianshou", ["tianshou", "torch", "gymnasium"]),
}
# one thread for every side (JAX's XLA CPU client reads XLA_FLAGS)
ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "JAX_PLATFORMS": "cpu",
              "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"}

# What every peer's worker starts with: its job, one thread, and the greedy player of the evaluations
# and the test (the same for every peer).
WORKER_PRELUDE = r'''
import importlib, json, os, sys, tempfile, time
import numpy as np, gymnasium as gym
module, seed, steps, eval_every, eval_seeds, test_seeds = json.loads(sys.argv[1])
try:
    import torch; torch.set_num_threads(1)
except ImportError:
    pass

ENVS = [gym.make("LunarLander-v3") for _ in range(16)]

def greedy(model, seeds):
    """Greedy return of one episode per seed, 16 episodes at a time through one batched predict
    (as lunar-dqn's Evaluator plays them): an episode depends only on its seed and the weights."""
    out, queue, live = [0.0] * len(seeds), list(enumerate(seeds)), {}
    def start(env):
        i, s = queue.pop(0); obs, _ = env.reset(seed=int(s)); live[env] = [i, obs, 0.0]
    for env in ENVS[:len(seeds)]:
        start(env)
    while live:
        envs = list(live)
        actions, _ = model.predict(np.stack([live[e][1] for e in envs]), deterministic=True)
        for env, action in zip(envs, actions):
            obs, r, term, trunc, _ = env.step(int(action)); live[env][1] = obs; live[env][2] += float(r)
            if term or trunc:
                i, _, total = live.pop(env)
                out[i] = total
                if queue:
                    start(env)
    return out

best_path = os.path.join(tempfile.mkdtemp(), "best_model")
'''

# SB3's and SBX's run: the RL Zoo's hyperparams/dqn.yml for LunarLander (see shared FACTS), the same
# greedy evaluations and test as ours, the best evaluation's model saved as EvalCallback does.
SB3_WORKER = WORKER_PRELUDE + r'''
from stable_baselines3.common.callbacks import BaseCallback
DQN = importlib.import_module(module).DQN

class Eval(BaseCallback):
    """Greedy evaluation every eval_every env steps on the fixed evaluation seeds; the best
    model saved (its time counted with the evaluations, not the training)."""
    def __init__(self):
        super().__init__(); self.eval_s = 0.0; self.first = None; self.curve = []; self.best = -np.inf
        self.best_step = None; self.start = time.monotonic()
    def _on_step(self):
        if self.num_timesteps % eval_every == 0:
            t = time.monotonic()
            mean = float(np.mean(greedy(self.model, eval_seeds)))
            if mean > self.best:
                self.best, self.best_step = mean, self.num_timesteps
                self.model.save(best_path)
            self.eval_s += time.monotonic() - t
            self.curve.append((self.num_timesteps, round(mean, 1)))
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
last = greedy(model, test_seeds)
best = greedy(DQN.load(best_path), test_seeds) if cb.best_step is not None else last
print(json.dumps({"first": cb.first, "train_s": train_s, "test_last": float(np.mean(last)),
                  "test_best": float(np.mean(best)), "best_step": cb.best_step, "curve": cb.curve}))
'''


# Tianshou's run: its own LunarLander example's settings (examples/box2d/lunarlander_dqn.py, found with
# Optuna; the same in its 1.x and 2.0 versions): 16 training envs stepped in this process
# (DummyVectorEnv), 16 env steps per collect and one gradient step per collect (update_per_step
# 0.0625), batch 128, a replay of 100k split over the envs, n-step 4, gamma 0.99, double DQN (the
# default), MSE loss, Adam at lr 0.013, the target copied every 500 gradient steps, an MLP 128-128
# with dueling Q and V heads of 128-128 each; 128 x 16 warm-up env steps before learning, collected
# as the example does, outside the training step (so at its eps_test 0.01), after which the trainer's
# start resets the envs (not the buffer), as Tianshou's does; then eps = max(0.73 x
# (1 - 5e-6)^t, 0.01), t the env steps since the warm-up. Its trainer, epochs, tests and stop rule are
# replaced by this protocol's: the budget counts every env step (the warm-up's too), the greedy
# evaluation runs at the first collect boundary at or past each multiple of eval_every, the best
# evaluation's weights are kept.
TIANSHOU_WORKER = WORKER_PRELUDE + r'''
from tianshou.algorithm import DQN
from tianshou.algorithm.modelfree.dqn import DiscreteQLearningPolicy
from tianshou.algorithm.optim import AdamOptimizerFactory
from tianshou.data import Collector, CollectStats, VectorReplayBuffer
from tianshou.env import DummyVectorEnv
from tianshou.utils.net.common import Net
from tianshou.utils.torch_utils import policy_within_training_step

N_ENVS, PER_COLLECT, UPDATES_PER_STEP, BATCH, HIDDEN = 16, 16, 0.0625, 128, [128, 128]
EPS_TRAIN, EPS_TEST, EPS_DECAY = 0.73, 0.01, 5e-6
WARMUP = BATCH * N_ENVS

np.random.seed(seed)  # Tianshou's epsilon-greedy draws from numpy's global stream
torch.manual_seed(seed)

def make_net():
    return Net(state_shape=8, action_shape=4, hidden_sizes=HIDDEN,
               dueling_param=({"hidden_sizes": HIDDEN}, {"hidden_sizes": HIDDEN}))

class Greedy:
    """The greedy player for greedy(): argmax of the network's Q-values (epsilon 0)."""
    def __init__(self, net):
        self.net = net
    def predict(self, obs, deterministic=True):
        with torch.no_grad():
            q, _ = self.net(torch.as_tensor(obs, dtype=torch.float32))
        return q.argmax(dim=1).numpy(), None

env = gym.make("LunarLander-v3")
net = make_net()
policy = DiscreteQLearningPolicy(model=net, action_space=env.action_space, eps_training=EPS_TRAIN,
                                 eps_inference=EPS_TEST)
algorithm = DQN(policy=policy, optim=AdamOptimizerFactory(lr=0.013), gamma=0.99, n_step_return_horizon=4,
                target_update_freq=500)
train_envs = DummyVectorEnv([lambda: gym.make("LunarLander-v3") for _ in range(N_ENVS)])
train_envs.seed([seed * N_ENVS + i for i in range(N_ENVS)])  # env i's first reset; then its own stream
collector = Collector[CollectStats](algorithm, train_envs, VectorReplayBuffer(100_000, N_ENVS),
                                    exploration_noise=True)
collector.reset()

eval_s, first, curve, best, best_step = 0.0, None, [], -np.inf, None
done, next_eval = 0, eval_every
start = time.monotonic()
while done < steps:
    if done < WARMUP:  # the example's warm-up: collected outside the training step, no learning
        done += collector.collect(n_step=PER_COLLECT).n_collected_steps
        if done >= WARMUP:  # then its trainer's start resets the envs (the buffer kept)
            collector.reset(reset_buffer=False)
    else:
        with policy_within_training_step(policy):
            policy.set_eps_training(max(EPS_TRAIN * (1 - EPS_DECAY) ** (done - WARMUP), EPS_TEST))
            n = collector.collect(n_step=PER_COLLECT).n_collected_steps
            done += n
            for _ in range(round(UPDATES_PER_STEP * n)):
                algorithm.update(buffer=collector.buffer, sample_size=BATCH)
    if done >= next_eval:
        t = time.monotonic()
        mean = float(np.mean(greedy(Greedy(net), eval_seeds)))
        if mean > best:
            best, best_step = mean, done
            torch.save(net.state_dict(), best_path)
        eval_s += time.monotonic() - t
        curve.append((done, round(mean, 1)))
        if mean >= 200 and first is None:
            first = (done, time.monotonic() - start - eval_s)
        while next_eval <= done:
            next_eval += eval_every
train_s = time.monotonic() - start - eval_s
last = greedy(Greedy(net), test_seeds)
if best_step is not None:
    best_net = make_net()
    best_net.load_state_dict(torch.load(best_path))
    best_test = greedy(Greedy(best_net), test_seeds)
else:
    best_test = last
print(json.dumps({"first": first, "train_s": train_s, "test_last": float(np.mean(last)),
                  "test_best": float(np.mean(best_test)), "best_step": best_step, "curve": curve,
                  "env_steps": done}))
'''

# the title of this script's tables before the protocol above (they are superseded by a new one)
OLD_TITLES = ("Time to solve: lunar-dqn default vs SB3 DQN (RL Zoo hyperparameters)",)
ZOO_PEERS = "the RL Zoo's DQN in SB3 and SBX"  # the title's peers, Tianshou's added when it runs


@dataclass
class Run:
    """One seed of one side."""

    first: tuple[int, float] | None  # (env steps, training s) at the first evaluation mean >= 200
    train_s: float                   # training seconds of the whole budget, evaluations excluded
    test_last: float                 # test mean of the last weights
    test_best: float                 # test mean of the best periodic evaluation's weights
    best_step: int | None            # env step of that evaluation
    others_cpu: float                # mean CPU cores other processes used during the run

    @classmethod
    def from_dict(cls, values: dict) -> Run:
        """A run as :func:`dataclasses.asdict` stored it in the state file (JSON: ``first`` a list)."""
        first = values["first"]
        return cls(**{**values, "first": tuple(first) if first else None})

    @property
    def solve_s(self) -> float:
        """Training seconds to solve; the whole budget's when never solved (censored)."""
        return self.first[1] if self.first else self.train_s


def ensure_peer(name: str, venvs: Path) -> Path:
    """The Python of a virtual environment holding the peer ``name``, made once and reused."""
    _, packages, module, _ = PEERS[name]
    venv = venvs / name
    python = venv / "bin" / "python"
    if not python.exists() or subprocess.run([str(python), "-c", f"import {module}"],
                                             capture_output=True).returncode != 0:
        print(f"installing {name} into {venv} ...", flush=True)
        subprocess.run([sys.executable, "-m", "venv", "--clear", str(venv)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "--quiet", packages[0]], check=True)
        # torch pinned again, so that no peer's requirement can pull another (CUDA) torch in
        subprocess.run([str(python), "-m", "pip", "install", "--quiet", *packages], check=True)
    return python


def peer_versions(python: Path, name: str) -> str:
    _, _, module, dists = PEERS[name]
    code = f"import importlib.metadata as m; print(', '.join(p + ' ' + m.version(p) for p in {dists!r}))"
    out = subprocess.run([str(python), "-c", code], capture_output=True, text=True)
    return out.stdout.strip() or module


def run_peer(python: Path, name: str, seed: int, args: argparse.Namespace, load: Load) -> Run:
    module = PEERS[name][2]
    job = [module, seed, args.steps, args.eval_every, eval_seeds(args.eval_episodes).tolist(),
           test_seeds(args.trials, 100).reshape(-1).tolist()]
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as handle:
        handle.write(TIANSHOU_WORKER if name == "tianshou" else SB3_WORKER)
    try:
        load.start()
        out = subprocess.run([str(python), handle.name, json.dumps(job)], capture_output=True, text=True,
                             env={**os.environ, **ONE_THREAD})
        others = load.others()
    finally:
        os.unlink(handle.name)
    if out.returncode != 0:
        sys.exit(f"{name} seed {seed} failed:\n{out.stderr[-3000:]}")
    r = json.loads(out.stdout.strip().splitlines()[-1])
    print(f"{name} seed {seed}: evaluations (env steps, mean) {r['curve']}", flush=True)
    return Run(tuple(r["first"]) if r["first"] else None, r["train_s"], r["test_last"], r["test_best"],
               r["best_step"], others)


def run_ours(seed: int, args: argparse.Namespace, load: Load, config_file: Path | None = None) -> Run:
    """One agent alone (K = 1), the default preset (or ``config_file``, a candidate such as a
    tuning study's best.yaml) with the common budget and evaluations."""
    config = lunar_dqn.make_config(None if config_file else "default", config_file, overrides={
        "env_steps": args.steps, "eval_every": args.eval_every, "eval_episodes": args.eval_episodes,
        "test_trials": args.trials, "test_episodes": 100, "seed": seed, "keep_best": True})
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"
        load.start()
        lunar_dqn.train(config, run)
        others = load.others()
        ev = rundir.read_evaluations(run)[0]
        test = rundir.read_test(run)["agents"][0]
        tensors, _ = load_checkpoint(run / rundir.CHECKPOINT)  # theta: the last weights
        shipped = lunar_dqn.load(run)  # the tested weights, with the layer sizes and config
    first, train_s, best_step = None, float("nan"), None
    best_mean = -np.inf
    columns = (ev["env_steps"], ev["mean_reward"], ev["wall_s"], ev["eval_s"])
    for env_steps, mean, wall, eval_s in zip(*columns, strict=True):
        train_s = float(wall - eval_s)
        if mean >= SOLVED_AT and first is None:
            first = (int(env_steps), train_s)
        if mean > best_mean:
            best_mean, best_step = float(mean), int(env_steps)
    policy = lunar_dqn.Policy(tensors["theta"], shipped.layout, shipped.configs)
    last = lunar_dqn.evaluate(policy, trials=args.trials, episodes=100)[0]["mean"]
    best = test["mean"] if test["tested_weights"] != "last" else last
    return Run(first, train_s, last, best, best_step, others)


def make_train_wall_s() -> float:
    """Wall seconds of `make train` (install already done, so training and its test), from a
    fresh output directory."""
    with tempfile.TemporaryDirectory() as tmp:
        began = time.monotonic()
        subprocess.run(["make", "-C", str(ROOT), "train", f"ARGS=--out {tmp}/run --no-progress"], check=True,
                       stdout=subprocess.DEVNULL, env={**os.environ, **ONE_THREAD})
        return time.monotonic() - began


def ratio_ci(theirs: np.ndarray, ours: np.ndarray) -> tuple[float, tuple[float, float]]:
    """Median of their times over median of ours, and its 95% bootstrap interval, resampling the
    seed pairs (a pair ran back to back, so under the same machine load)."""
    def ratio(index: np.ndarray) -> float:
        i = index.astype(int)
        return float(np.median(theirs[i]) / np.median(ours[i]))

    return ratio(np.arange(len(ours))), bootstrap_ci(np.arange(len(ours)), statistic=ratio)


def code_key() -> str:
    """Git tree hashes of the code a seed's result depends on: the package and this script. A
    commit elsewhere (docs, tests) leaves them, so a run may go on across commits."""
    paths = ["src", "benchmarks/time_to_solve.py"]
    git = ["git", "-C", str(ROOT)]
    out = subprocess.run([*git, "rev-parse", *(f"HEAD:{p}" for p in paths)], capture_output=True, text=True)
    if out.returncode != 0:
        return "unknown (not a git checkout)"
    dirty = subprocess.run([*git, "status", "--porcelain", "--", *paths], capture_output=True, text=True).stdout
    return " ".join(out.stdout.split()) + (" + uncommitted changes" if dirty.strip() else "")


def load_state(path: Path, key: dict, fresh: bool) -> dict:
    """The seeds finished so far under ``key`` (this run's arguments and code), from ``path``;
    an empty state if there is none or ``fresh``. Finished seeds of other arguments or code are
    refused (exit 2), so that one table never mixes two configurations."""
    if fresh or not path.exists():
        return {"key": key, "seeds": {}}
    try:
        state = json.loads(path.read_text())
        stored = state["key"]
        state["seeds"] = {int(seed): v for seed, v in state["seeds"].items()}
    except (OSError, ValueError, KeyError, TypeError) as err:
        print(f"time_to_solve: {path} is not a state file of this script ({err}); remove it or pass --fresh",
              file=sys.stderr)
        sys.exit(2)
    if stored != key:
        diff = ", ".join(f"{k}: {stored.get(k)!r} there, {v!r} now" for k, v in key.items() if stored.get(k) != v)
        print(f"time_to_solve: {path} holds {len(state['seeds'])} seeds of another run ({diff}); "
              "rerun with its arguments, or pass --fresh to start over", file=sys.stderr)
        sys.exit(2)
    return state


def save_state(path: Path, state: dict) -> None:
    """Write the state atomically (a kill mid-write leaves the previous one)."""
    seeds = {str(k): v for k, v in state["seeds"].items()}
    rundir.write_atomic(path, json.dumps({"key": state["key"], "seeds": seeds}, indent=1).encode())


def provenance(state: dict, seeds: list[int], code: str) -> str:
    """Which day and commit each seed ran at, and the machine's speed at its start."""
    when: dict[tuple[str, str], list[str]] = {}
    for s in seeds:
        when.setdefault((state["seeds"][s]["date"], state["seeds"][s]["commit"]), []).append(str(s))
    ran = "; ".join(f"{d} at commit `{c}` (seeds {', '.join(ss)})" for (d, c), ss in sorted(when.items()))
    speed = ", ".join(f"{s}: {state['seeds'][s]['raw_env_steps_s']:,.0f}" for s in seeds)
    return (f"Seeds ran on {ran}; package code `{code}`. The machine's speed at each seed's start "
            f"(LunarLander-v3 steps/s, random actions, one core): {speed}.")


def _fmt_ci(ci: tuple[float, float], digits: int = 1) -> str:
    return f"[{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"


def table(sides: dict[str, list[Run]], seeds: list[int], args: argparse.Namespace) -> list[str]:
    names = list(sides)
    lines = ["| seed | side | env steps to >= 200 | training s to solve | test, last weights | "
             "test, best evaluation's weights (its step) | other processes' CPU (cores) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for i, s in enumerate(seeds):
        for n in names:
            r = sides[n][i]
            step = f"{r.first[0]:,}" if r.first else "never"
            solve = f"{r.solve_s:.0f}" if r.first else f"({r.solve_s:.0f})"
            lines.append(f"| {s} | {n} | {step} | {solve} | {r.test_last:.1f} | {r.test_best:.1f} ({r.best_step}) | "
                         f"{r.others_cpu:.2f} |")
    ours = sides[names[0]]
    ours_t = np.array([r.solve_s for r in ours])
    out = ["", f"Budget: {args.steps:,} env steps for every side; a greedy {args.eval_episodes}-episode evaluation "
           f"every {args.eval_every:,}. Training seconds in parentheses: never solved, the whole budget's "
           "training seconds counted (censored), so medians are over all seeds.", ""]
    rows = ["| side | seeds solved | median training s to solve [95% CI] | ratio to lunar-dqn [95% CI] | "
            "env steps/s while training | test IQM, last [95% CI] | test IQM, best eval [95% CI] |",
            "| --- | --- | --- | --- | --- | --- | --- |"]
    for n in names:
        runs = sides[n]
        t = np.array([r.solve_s for r in runs])
        last, best = np.array([r.test_last for r in runs]), np.array([r.test_best for r in runs])
        solved = sum(r.first is not None for r in runs)
        rate = np.median([args.steps / r.train_s for r in runs])
        if n == names[0]:
            ratio_cell = "1"
        else:
            ratio, ci = ratio_ci(t, ours_t)
            ratio_cell = f"{ratio:.2f}x {_fmt_ci(ci, 2)}"
        rows.append(f"| {n} | {solved}/{len(runs)} | {np.median(t):.0f} {_fmt_ci(bootstrap_ci(t, np.median), 0)} | "
                    f"{ratio_cell} | {rate:,.0f} | {iqm(last):.1f} {_fmt_ci(bootstrap_ci(last))} | "
                    f"{iqm(best):.1f} {_fmt_ci(bootstrap_ci(best))} |")
    out += rows
    others = np.array([r.others_cpu for runs in sides.values() for r in runs])
    out += ["", f"Headline: training seconds to solve (median over all seeds, censored at the budget) and the "
            f"test of the best periodic evaluation's weights, for every side alike (the default preset ships "
            f"with `keep_best`); the last weights' test is beside it. Ratio: the side's median over lunar-dqn's, "
            f"> 1 means lunar-dqn is faster; intervals are percentile bootstraps over the "
            f"{len(seeds)} seed pairs (`lunar_dqn.core.stats.bootstrap_ci`). Test: {args.trials} x 100 greedy "
            f"episodes, epsilon 0, on test seeds no choice used. Machine load: other processes used "
            f"{others.mean():.2f} cores on average (max {others.max():.2f} over a run) of {os.cpu_count()}."]
    return lines + out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="seeds per side (default 5)")
    parser.add_argument("--seed-base", type=int, default=1000,
                        help="first agent seed (default 1000: no tuning used seeds 1000+; tuning used 0-2, "
                             "earlier runs of this benchmark 0-4)")
    parser.add_argument("--steps", type=int, default=100_000, help="env-step budget of every side (the Zoo's 100k)")
    parser.add_argument("--eval-every", type=int, default=10_000, help="env steps between greedy evaluations")
    parser.add_argument("--eval-episodes", type=int, default=100, help="episodes per greedy evaluation")
    parser.add_argument("--trials", type=int, default=10, help="test trials of 100 episodes (default 10)")
    parser.add_argument("--peers", default="sb3",
                        help="comma-separated peers: sb3, sbx, tianshou (default sb3; '' for none)")
    parser.add_argument("--candidate", type=Path, default=None,
                        help="a config file (e.g. a study's best.yaml) trained as one more side, right after "
                             "the default on each seed: the confirmation of a retune")
    parser.add_argument("--venvs", type=Path, default=Path(tempfile.gettempdir()) / "lunar-dqn-bench-venvs",
                        help="folder of the peers' virtual environments (made once, reused)")
    parser.add_argument("--make-train", action="store_true",
                        help="also time `make train` as a user runs it (one more default training)")
    parser.add_argument("--docs", type=Path, default=None, help="write the table here instead of docs/benchmarks.md")
    parser.add_argument("--no-docs", action="store_true", help="print only")
    parser.add_argument("--state", type=Path, default=None,
                        help="finished seeds are kept here, so that a stopped run goes on where it stopped "
                             "(same arguments and code); default runs/time_to_solve/<hash of both>.json")
    parser.add_argument("--fresh", action="store_true", help="discard the finished seeds in --state")
    args = parser.parse_args()
    peers = [p.strip() for p in args.peers.split(",") if p.strip()]
    bad = [p for p in peers if p not in PEERS]
    if bad or args.seeds < 1 or args.steps < args.eval_every or args.eval_every < 1:
        print(f"time_to_solve: bad arguments (unknown peers {bad} of {sorted(PEERS)}, or --seeds < 1, or "
              "--steps < --eval-every); fix them and run again", file=sys.stderr)
        sys.exit(2)
    os.environ.update(ONE_THREAD)
    torch.set_num_threads(1)
    pythons = {p: ensure_peer(p, args.venvs) for p in peers}
    seeds = [args.seed_base + i for i in range(args.seeds)]
    candidate = CANDIDATE if args.candidate else None
    names = ["lunar-dqn", *([candidate] if candidate else []), *(PEERS[p][0] for p in peers)]
    key = {"steps": args.steps, "eval_every": args.eval_every, "eval_episodes": args.eval_episodes,
           "trials": args.trials, "peers": peers, "code": code_key()}
    if args.candidate:
        key["candidate"] = hashlib.sha1(args.candidate.read_bytes()).hexdigest()[:12]
    digest = hashlib.sha1(json.dumps(key, sort_keys=True).encode()).hexdigest()[:12]
    state_path = args.state or ROOT / "runs" / "time_to_solve" / f"{digest}.json"
    state = load_state(state_path, key, args.fresh)
    load = Load()
    for s in seeds:  # alternating, so a change in the machine's load hits every side alike
        if s in state["seeds"]:
            print(f"seed {s}: finished before ({state['seeds'][s]['date']}, commit {state['seeds'][s]['commit']})",
                  flush=True)
            continue
        done = {"date": date.today().isoformat(), "commit": _COMMIT_AT_START,
                "raw_env_steps_s": raw_env_steps_per_s(40_000)}  # the machine's speed at the seed's start
        done["lunar-dqn"] = asdict(run_ours(s, args, load))
        if candidate:
            done[candidate] = asdict(run_ours(s, args, load, args.candidate))
        for p in peers:
            done[PEERS[p][0]] = asdict(run_peer(pythons[p], p, s, args, load))
        state["seeds"][s] = done
        save_state(state_path, state)
        print(f"seed {s}: " + "; ".join(f"{n} {done[n]}" for n in names), flush=True)
    sides = {n: [Run.from_dict(state["seeds"][s][n]) for s in seeds] for n in names}
    lines = table(sides, seeds, args)
    lines += ["", provenance(state, seeds, key["code"])]
    if args.make_train:
        load.start()
        wall = make_train_wall_s()
        lines += [""]
        lines.append(f"`make train` (installed already; the default preset as shipped, training and its test): "
                     f"{wall:.0f} s wall, other processes using {load.others():.2f} cores.")
    versions = "; ".join(f"{PEERS[p][0]}: {peer_versions(pythons[p], p)}" for p in peers)
    lines += ["", "A peer's last weights come after its final gradient steps, which follow its last evaluation "
                 "(ours evaluate after the step's learning), so a best evaluation at the budget's last step can "
                 "still test differently from the last weights."]
    if "sbx" in peers:
        lines += ["", "SBX's DQN takes the same hyperparameters but has no gradient clipping (SB3 clips at 10)."]
    if "tianshou" in peers:
        eps_end = max(0.73 * (1 - 5e-6) ** max(args.steps - 2048, 0), 0.01)
        lines += ["", "Tianshou's DQN takes its LunarLander example's settings (`examples/box2d/lunarlander_dqn.py`): "
                      "16 training envs in one process (`DummyVectorEnv`), one gradient step per 16 env steps, batch "
                      "128, replay 100k, n-step 4, double DQN, lr 0.013, target every 500 gradient steps, dueling "
                      "MLP 128-128 with 128-128 heads, 2,048 warm-up env steps at epsilon 0.01, then epsilon "
                      f"max(0.73 x (1 - 5e-6)^t, 0.01), t the env steps since (so {eps_end:.2f} at the budget's "
                      "end); evaluated at the collect boundary at or past each multiple of the evaluation period."]
    versus = (f"a candidate, {args.candidate}" if candidate else
              ZOO_PEERS + (", and Tianshou's DQN" if "tianshou" in peers else ""))
    title = f"## Time to solve: lunar-dqn default vs {versus} ({date.today().isoformat()})"
    block = "\n".join([title, "", f"Command: `{command_line()}`  ",
                       f"Machine: {machine()}, one "
                       f"thread each, one run at a time{'; ' + versions if versions else ''}. Agent seeds "
                       f"{seeds[0]}-{seeds[-1]}: held out (the tuning studies used seeds below 1000, earlier runs "
                       "of this benchmark 0-4).", "", *lines, "", ""])
    # a table of all three peers supersedes the one of SB3 and SBX alone
    all_peers = {"sb3", "sbx", "tianshou"} <= set(peers)
    supersedes = (f"Time to solve: lunar-dqn default vs {ZOO_PEERS}",) if all_peers else ()
    publish(block, not args.no_docs, args.docs, replaces=() if candidate else OLD_TITLES + supersedes)


if __name__ == "__main__":
    main()
