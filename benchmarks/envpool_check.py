"""Does EnvPool's C++ LunarLander-v3 give Gymnasium's episodes, and is it faster? (issue 27's
"the second core" asks before EnvPool may step our envs: a run must stay the same episodes.)

Resets both with the same seeds and compares the first observations, then times EnvPool
stepping 16 envs on one thread against Gymnasium's base env, one step at a time. EnvPool is a
peer's library: it goes in its own venv, never into the package::

    python -m venv /tmp/envpool-venv
    echo "$PWD/.venv/lib/python3.11/site-packages" > /tmp/envpool-venv/lib/python3.11/site-packages/main.pth
    /tmp/envpool-venv/bin/pip install envpool
    /tmp/envpool-venv/bin/python benchmarks/envpool_check.py
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from _report import command_line, machine, publish


def first_observations(seeds: list[int]) -> list[tuple[int, np.ndarray, np.ndarray]]:
    import envpool

    out = []
    for seed in seeds:
        ours, _ = gym.make("LunarLander-v3").unwrapped.reset(seed=seed)
        theirs, _ = envpool.make("LunarLander-v3", env_type="gymnasium", num_envs=1, seed=seed).reset()
        out.append((seed, ours, theirs[0]))
    return out


def us_per_step(steps: int) -> tuple[float, float]:
    """(EnvPool, Gymnasium) µs per env step: 16 envs a call on one thread; one env a call."""
    import envpool

    pool = envpool.make("LunarLander-v3", env_type="gymnasium", num_envs=16, batch_size=16, num_threads=1, seed=0)
    pool.reset()
    began = time.perf_counter()
    for i in range(steps // 16):
        pool.step(np.full(16, i % 4))
    theirs = (time.perf_counter() - began) / (steps // 16 * 16) * 1e6
    env = gym.make("LunarLander-v3").unwrapped
    env.reset(seed=0)
    began = time.perf_counter()
    for i in range(steps):
        if env.step(i % 4)[2]:
            env.reset(seed=i)
    return theirs, (time.perf_counter() - began) / steps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=32_000)
    parser.add_argument("--no-write", action="store_true", help="print only; leave docs/benchmarks.md alone")
    args = parser.parse_args()
    import envpool

    rows = [f"| {seed} | {np.array2string(a[:4], precision=4)} | {np.array2string(b[:4], precision=4)} | "
            f"{'yes' if np.array_equal(a, b) else 'no'} |" for seed, a, b in first_observations([0, 1, 2])]
    theirs, ours = us_per_step(args.steps)
    same = all(r.endswith("yes |") for r in rows)
    block = "\n".join([
        "## EnvPool's LunarLander-v3 against Gymnasium's",
        "",
        f"`{command_line()}` on {machine()}, EnvPool {envpool.__version__}, Gymnasium {gym.__version__}.",
        "",
        "| reset seed | Gymnasium: first observation (x, y, vx, vy) | EnvPool | the same |",
        "| ---: | --- | --- | --- |",
        *rows,
        "",
        f"One thread: EnvPool {theirs:.1f} µs per env step (16 envs a call), Gymnasium's base env "
        f"{ours:.1f} µs (one a call). "
        + f"EnvPool is {ours / theirs:.2f}x as fast per env step. "
        + ("The same episodes: EnvPool could step our envs." if same else
           "But not the same episodes for the same seeds (its own random engine draws the terrain and "
           "the first push), so a run stepped by EnvPool would not be the run its config names, nor "
           "the committed runs' and the tests' episodes: not used. (At the default's replay ratio the "
           "env is about 5% of a training's env step here; the learner is the rest.)"),
    ])
    publish(block, write=not args.no_write)


if __name__ == "__main__":
    main()
