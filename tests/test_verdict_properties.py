"""Properties of an experiment's verdicts (Hypothesis, derandomized): a claim's verdict is a
function of its seeds' numbers, not of the order the runs are listed in or of the seeds' labels;
and a seed that agrees with a claim that holds never turns it into "does not hold"."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lunar_dqn.experiments.verdicts import DOES_NOT_HOLD, HOLDS, RunResult, VariantStats, check_finding

LABELS = ("a", "b", "c")
# kind -> the labels it names: one label, a list of them, or an [A, B] pair
FINDINGS = [{"solved": ["a"]}, {"solved": ["a", "b"]}, {"never_solved": ["a"]}, {"best": ["a"]},
            {"better": ["a", "b"]}, {"faster": ["a", "b"]}, {"similar": ["a", "b"]}]

# a seed: its test mean (None: diverged) and the episode its 100-episode mean reached 200 (inf: never)
test_means = st.integers(119, 280).map(lambda t: None if t == 119 else float(t))
solves = st.one_of(st.just(math.inf), st.integers(100, 900).map(float))
seeds = st.tuples(test_means, solves)
populations = st.lists(st.lists(seeds, min_size=3, max_size=5), min_size=3, max_size=3)


def _run(label: str, seed: int, test: float | None, solve: float) -> RunResult:
    return RunResult(f"{label}{seed}", seed, test, [], np.zeros(0), np.zeros(0), math.nan, solve, solve * 300, 1.0,
                     0, test is None)


def _variants(population: list[list[tuple[float | None, float]]],
              labels: list[list[int]] | None = None) -> list[VariantStats]:
    """One variant per label of its seeds (test, solve); seed numbers 0.. unless ``labels`` gives them."""
    out = []
    for v, (label, runs) in enumerate(zip(LABELS, population, strict=True)):
        numbers = labels[v] if labels else list(range(len(runs)))
        out.append(VariantStats(label, [_run(label, n, t, s) for n, (t, s) in zip(numbers, runs, strict=True)],
                                len(runs)))
    return out


@settings(max_examples=25, deadline=None)
@given(finding=st.sampled_from(FINDINGS), population=populations, data=st.data())
def test_a_verdict_does_not_depend_on_the_order_or_the_labels_of_the_seeds(finding: dict, population: list,
                                                                          data: st.DataObject):
    claim = {"claim": "", **finding}
    verdict, evidence = check_finding(claim, _variants(population))
    shuffled = [data.draw(st.permutations(runs)) for runs in population]
    relabelled = [data.draw(st.lists(st.integers(0, 10**6), min_size=len(runs), max_size=len(runs), unique=True))
                  for runs in shuffled]
    assert check_finding(claim, _variants(shuffled, relabelled)) == (verdict, evidence)
    listed = data.draw(st.permutations(_variants(shuffled, relabelled)))  # the variants in another order too
    assert check_finding(claim, listed)[0] == verdict


def _agreeing(kind: str, population: list[list[tuple[float | None, float]]],
              data: st.DataObject) -> tuple[int, tuple[float | None, float]]:
    """(variant, seed): a new seed of the claim's first variant that agrees with a ``kind`` claim:
    a test at or above 200 (solved); never at 200, in training or the test (never_solved); a test
    at least every seed's (best, better); a solve no later than every seed's (faster)."""
    tests = [t for runs in population for t, _ in runs if t is not None]
    solved = [s for runs in population for _, s in runs if math.isfinite(s)]
    if kind == "solved":
        return 0, (float(data.draw(st.integers(200, 300))), data.draw(solves))
    if kind == "never_solved":
        return 0, (data.draw(st.one_of(st.none(), st.integers(100, 199).map(float))), math.inf)
    if kind in ("best", "better"):
        return 0, (max(tests, default=200.0) + data.draw(st.integers(0, 50)), data.draw(solves))
    return 0, (data.draw(test_means), min(solved, default=500.0) - data.draw(st.integers(0, 50)))


@settings(max_examples=25, deadline=None)
@given(finding=st.sampled_from([f for f in FINDINGS if "similar" not in f]), population=populations,
       data=st.data())
def test_a_seed_that_agrees_never_turns_holds_into_does_not_hold(finding: dict, population: list,
                                                                  data: st.DataObject):
    claim = {"claim": "", **finding}
    kind = next(iter(finding))
    before = check_finding(claim, _variants(population))[0]
    variant, seed = _agreeing(kind, population, data)
    grown = [runs + [seed] if v == variant else runs for v, runs in enumerate(population)]
    after = check_finding(claim, _variants(grown))[0]
    assert not (before == HOLDS and after == DOES_NOT_HOLD), (before, after)
