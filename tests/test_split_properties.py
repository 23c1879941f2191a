"""Property of jobs.split's pair (Hypothesis, derandomized): a population's logs split into any
contiguous shares and merged back equal the unsplit run's, byte for byte, agent order kept: for
any population size, shares, envs per agent, per-agent step budgets (a last tick that steps only
some of an agent's envs) and episode lengths."""

from __future__ import annotations

import tempfile
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from lunar_dqn.io import rundir


def one_process_log(budgets: list[int], lengths: list[list[int]], envs: int) -> str:
    """episodes.csv as one process writes it: every tick each active agent steps ``envs`` envs
    (its last tick only the steps its budget has left, from env 0), and each episode that ended
    is a row, in slot order (agent, then env), with the agent's env steps after the tick.
    ``lengths[k]``: the lengths of agent k's episodes, cycled over its envs' episodes."""
    rows, steps, episodes = [], [0] * len(budgets), [0] * len(budgets)
    running = [[0] * envs for _ in budgets]   # steps into each env's episode
    started = [[e for e in range(envs)] for _ in budgets]  # each env's episode number, into lengths[k]
    tick = 0
    while any(s < b for s, b in zip(steps, budgets, strict=True)):
        tick += 1
        for k, budget in enumerate(budgets):
            stepped = min(envs, budget - steps[k])
            steps[k] += max(stepped, 0)
            for e in range(max(stepped, 0)):
                running[k][e] += 1
                if running[k][e] == lengths[k][started[k][e] % len(lengths[k])]:
                    rows.append(f"{k},{episodes[k]},{steps[k]},-{tick}.5,{running[k][e]},1,,{e},{tick / 8:.3f}\n")
                    episodes[k] += 1
                    running[k][e], started[k][e] = 0, started[k][e] + envs
    return ",".join(rundir.EPISODE_COLUMNS) + "\n" + "".join(rows)


@st.composite
def populations(draw: st.DrawFn) -> tuple[list[int], list[list[int]], int, list[tuple[int, int]]]:
    """(budgets, episode lengths, envs, shares): 1-6 agents, 1-4 envs, any contiguous shares."""
    agents = draw(st.integers(1, 6))
    envs = draw(st.integers(1, 4))
    budgets = draw(st.lists(st.integers(1, 40), min_size=agents, max_size=agents))
    lengths = draw(st.lists(st.lists(st.integers(1, 7), min_size=1, max_size=4), min_size=agents, max_size=agents))
    cuts = sorted(draw(st.sets(st.integers(1, agents - 1), max_size=agents - 1))) if agents > 1 else []
    bounds = list(zip([0, *cuts], [*cuts, agents], strict=True))
    return budgets, lengths, envs, bounds


@settings(max_examples=200, deadline=None)
@given(population=populations())
def test_any_split_then_merge_of_a_population_gives_back_its_log(population: tuple) -> None:
    budgets, lengths, envs, bounds = population
    with tempfile.TemporaryDirectory() as where:
        whole = Path(where) / "whole.csv"
        whole.write_text(one_process_log(budgets, lengths, envs))
        shares = [Path(where) / f"share{a}.csv" for a, _ in bounds]
        for (a, b), share in zip(bounds, shares, strict=True):
            rundir.split_csv(whole, share, a, b)
            alone = one_process_log(budgets[a:b], lengths[a:b], envs)  # the share as a run of its own
            assert share.read_text() == alone
        size = rundir.merge_csv(Path(where) / "merged.csv", shares, [a for a, _ in bounds], envs)
        assert (Path(where) / "merged.csv").read_bytes() == whole.read_bytes() and size == whole.stat().st_size
