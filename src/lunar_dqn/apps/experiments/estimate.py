"""A rough time estimate for an experiment plan, from training rates measured on one machine.

The rates are those of ``docs/benchmarks.md`` ("The whole paper on this machine",
``python benchmarks/paper_time.py --steps 6000 --reduced gamma --reduced-episodes 150`` at
commit 90e0c50, a shared 2-core x86 CPU, one thread per process): the `paper` preset, compiled,
12 agents in one process. Another machine, preset (batch size, gradient steps per env step) or
population size trains at other rates, so the estimate says where its numbers come from.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

SOURCE = "rates of the paper preset measured on a 2-core x86 CPU (docs/benchmarks.md, benchmarks/paper_time.py)"

# total agent-steps/s of 12 `paper` agents in one process, by hidden layer sizes
RATES: dict[tuple[int, ...], float] = {
    (32, 16): 4636, (64, 32): 3799, (96, 48): 3547, (128, 64): 3252, (192, 96): 2611, (256, 128): 2207,
    (512, 256): 779, (128, 64, 32): 3290, (256, 128, 64): 1942, (512, 256, 128): 758,
}
# one `paper` agent alone trains at 804 agent-steps/s, 6 at 2,326 in total (docs/benchmarks.md,
# "Training throughput"): a small population gets this share of the K = 12 rate, linear in between
ONE_AGENT_SHARE = 804 / 2207
FULL_FROM_K = 6
STEPS_PER_EPISODE = 112_000_000 / 132 / 2000  # the paper's logs: about 424 env steps a training episode
TWO_PROCESS_EFFICIENCY = 0.99                 # two processes on two cores, measured by paper_time.py


def _weights(sizes: Sequence[int], obs: int = 8, actions: int = 4) -> int:
    dims = [obs, *sizes, actions]
    return sum(a * b + b for a, b in zip(dims, dims[1:], strict=False))


def rate(hidden_sizes: Sequence[int], k: int) -> float:
    """Total agent-steps/s of a population of ``k`` agents of this network: the measured rate, or
    that of the measured network nearest in weight count."""
    sizes = tuple(hidden_sizes)
    if sizes not in RATES:
        sizes = min(RATES, key=lambda s: abs(_weights(s) - _weights(hidden_sizes)))
    share = 1.0 if k >= FULL_FROM_K else ONE_AGENT_SHARE + (1 - ONE_AGENT_SHARE) * (k - 1) / (FULL_FROM_K - 1)
    return RATES[sizes] * share


def env_steps(config: Any) -> float:
    """A run's env steps: its ``env_steps`` budget, or its episodes at the paper's mean length."""
    kind, n = config.budget
    return float(n) if kind == "env_steps" else n * STEPS_PER_EPISODE


def population_seconds(configs: Sequence[Any]) -> float:
    """Training seconds of one population of runs (its agents step in lockstep, so the longest
    budget counts for every agent still running; here, simply the largest)."""
    k = len(configs)
    return max(env_steps(c) for c in configs) * k / rate(configs[0].hidden_sizes, k)


def plan_seconds(populations: Sequence[Sequence[Any]], workers: int) -> float:
    """Training seconds of every population over ``workers`` processes (no less than the longest)."""
    each = [population_seconds(p) for p in populations]
    if not each:
        return 0.0
    parallel = max(1, min(workers, len(each)))
    efficiency = 1.0 if parallel == 1 else TWO_PROCESS_EFFICIENCY
    return max(max(each), sum(each) / (parallel * efficiency))


# the final test's µs per env step, 64 episodes in flight, one process (docs/benchmarks.md, "The final
# test of a hovering lander", AMD EPYC, 2026-12-18), and a test episode's steps: a lander that lands
# (about 200-250) to one that hovers to the time limit
TEST_US_PER_STEP = 72
TEST_EPISODE_STEPS = (200, 1000)


def test_seconds(populations: Sequence[Sequence[Any]], workers: int) -> tuple[float, float]:
    """(fewest, most) seconds of every run's final test over ``workers`` processes: the test's
    episodes at :data:`TEST_EPISODE_STEPS` steps each, :data:`TEST_US_PER_STEP` a step."""
    episodes = sum(c.test_trials * c.test_episodes for pop in populations for c in pop)
    parallel = max(1, min(workers, len(populations)))
    return tuple(episodes * steps * TEST_US_PER_STEP / 1e6 / parallel for steps in TEST_EPISODE_STEPS)  # type: ignore[return-value]


def describe(seconds: float) -> str:
    """``seconds`` as "about 45 s", "about 12 min" or "about 7.5 h"."""
    if seconds < 90:
        return f"about {seconds:.0f} s"
    if seconds < 5400:
        return f"about {seconds / 60:.0f} min"
    return f"about {seconds / 3600:.1f} h"
