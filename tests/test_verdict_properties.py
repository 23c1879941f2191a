"""Properties of an experiment's verdicts (Hypothesis, derandomized): a claim's verdict is a
function of its seeds' numbers, not of the order the runs are listed in or of the seeds' labels;
and a seed that agrees with a claim that holds never turns it into "does not hold". Then each
kind's verdict and evidence in words from seeds whose intervals are known by hand, and a run's
numbers read back from its files."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lunar_dqn.apps.experiments.verdicts import (
    DOES_NOT_HOLD,
    HOLDS,
    RunResult,
    VariantStats,
    alike,
    check_finding,
    load_run,
    num_text,
    rank,
)
from lunar_dqn.io import rundir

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


# --- each verdict's evidence in words, from seeds whose intervals are known by hand -------------
# three equal seeds: IQM and interval are that value; 100, 200, 300: IQM 200 (the middle, and a
# quarter of each end), interval [100, 300] (all three resampled alike: 1 in 27 > 2.5%)

def _same(label: str, test: float, n: int = 3) -> VariantStats:
    return _variants_of({label: [(test, math.inf)] * n})[0]


def _variants_of(seeds: dict[str, list[tuple[float | None, float]]]) -> list[VariantStats]:
    return [VariantStats(label, [_run(label, n, t, s) for n, (t, s) in enumerate(runs)], len(runs))
            for label, runs in seeds.items()]


def test_solved_and_never_solved_say_which_intervals_and_runs_decide():
    spread = _variants_of({"a": [(100.0, math.inf), (200.0, math.inf), (300.0, math.inf)]})[0]
    by = [_same("hi", 200.0), _same("lo", 150.0), spread]
    assert check_finding({"solved": ["hi"]}, by) == (
        HOLDS, "hi: IQM 200.0 [200.0, 200.0] (every interval at or above 200)")
    assert check_finding({"solved": ["hi", "lo"]}, by) == (
        DOES_NOT_HOLD, "hi: IQM 200.0 [200.0, 200.0]; lo: IQM 150.0 [150.0, 150.0] (an interval below 200)")
    assert check_finding({"solved": ["a"]}, by) == (
        "cannot tell", "a: IQM 200.0 [100.0, 300.0] (an interval straddles 200)")
    assert check_finding({"solved": ["lo"]}, [_same("lo", 199.9)])[0] == DOES_NOT_HOLD  # just below 200
    ends = _variants_of({"e": [(100.0, math.inf), (200.0, math.inf), (200.0, math.inf)]})  # [100, 200]
    assert check_finding({"solved": ["e"]}, ends)[0] == "cannot tell"  # an interval that ends at 200 is not below it
    never = _variants_of({"n": [(150.0, math.inf), (None, math.inf), (120.0, math.inf)],
                          "m": [(150.0, math.inf)] * 3})
    assert check_finding({"never_solved": ["n", "m"]}, never) == (
        HOLDS, "n: IQM 135.0 [120.0, 150.0], best test mean 150.0, 1 of 3 diverged, 0/3 reached 200 in training; "
               "m: IQM 150.0 [150.0, 150.0], best test mean 150.0, 0/3 reached 200 in training (no run reached 200)")


def test_best_better_and_similar_name_the_intervals_that_decide():
    by = [_same("e", 10.0), _same("c", 100.0), _same("a", 300.0), _same("d", 50.0), _same("b", 200.0)]
    top4 = ("a: IQM 300.0 [300.0, 300.0]; b: IQM 200.0 [200.0, 200.0]; c: IQM 100.0 [100.0, 100.0]; "
            "d: IQM 50.0 [50.0, 50.0]")  # by IQM, highest first, four of them
    assert check_finding({"best": ["a"]}, by) == (HOLDS, top4 + " (an interval above every other variant's)")
    assert check_finding({"best": ["b"]}, by) == (DOES_NOT_HOLD, top4 + " (another variant's interval lies above)")
    assert check_finding({"best": ["a"]}, by[2:3]) == (HOLDS, "a: IQM 300.0 [300.0, 300.0] (no other variant)")
    tie = [_same("a", 300.0), _same("b", 300.0)]
    assert check_finding({"best": ["a"]}, tie)[1].endswith(" (the intervals overlap)")
    assert check_finding({"better": [["a", "b"], ["c", "d"]]}, by) == (
        HOLDS, "a: IQM 300.0 [300.0, 300.0] vs b: IQM 200.0 [200.0, 200.0]; "
               "c: IQM 100.0 [100.0, 100.0] vs d: IQM 50.0 [50.0, 50.0]")
    assert check_finding({"better": ["d", "c"]}, by) == (
        DOES_NOT_HOLD, "d: IQM 50.0 [50.0, 50.0] vs c: IQM 100.0 [100.0, 100.0] "
                       "(an interval of the second lies above the first's)")
    assert check_finding({"better": ["a", "b"]}, tie)[1].endswith(" (the intervals overlap or tie)")
    assert check_finding({"similar": [["a", "b"], ["c", "d"]]}, by) == (
        DOES_NOT_HOLD, "a: IQM 300.0 [300.0, 300.0] vs b: IQM 200.0 [200.0, 200.0]; "
                       "c: IQM 100.0 [100.0, 100.0] vs d: IQM 50.0 [50.0, 50.0] (disjoint intervals)")
    assert check_finding({"similar": ["a", "b"]}, tie)[1].endswith(" (the intervals overlap: no difference detected)")


def _solving(label: str, episodes: list[float]) -> VariantStats:
    return _variants_of({label: [(250.0, s) for s in episodes]})[0]


def test_faster_compares_median_solves_in_the_unit_it_names():
    """Medians of 200, 300, 400 episodes: 300, interval [200, 400] (two picks alike in 3: 7 in 27);
    env steps are 300 per episode here."""
    fast, slow = _solving("f", [200.0, 300.0, 400.0]), _solving("s", [600.0, 700.0, 800.0])
    suffix = " (median until the 100-episode mean reached 200, 95% interval)"
    assert check_finding({"faster": ["f", "s"]}, [fast, slow]) == (
        HOLDS, "f 300 [200, 400] vs s 700 [600, 800] episodes" + suffix)
    assert check_finding({"faster": ["s", "f"], "by": "env_steps"}, [fast, slow]) == (
        DOES_NOT_HOLD, "s 210,000 [180,000, 240,000] vs f 90,000 [60,000, 120,000] env steps" + suffix)
    never = _solving("n", [math.inf] * 3)
    assert check_finding({"faster": [["f", "s"], ["f", "n"]]}, [fast, slow, never]) == (
        HOLDS, "f 300 [200, 400] vs s 700 [600, 800] episodes; f 300 [200, 400] vs n never [never, never] episodes"
        + suffix)  # one that never solves is slower
    some = _solving("o", [300.0, 400.0, math.inf])  # median 400; 2 of 3 picks never: 7 in 27
    assert check_finding({"faster": ["f", "o"]}, [fast, some]) == (
        "cannot tell", "f 300 [200, 400] vs o 400 [300, never] episodes" + suffix
        + " (the intervals overlap, or neither reached 200)")
    touching, overlapping = _solving("t", [400.0, 500.0, 600.0]), _solving("v", [300.0, 400.0, 500.0])
    for other in (touching, overlapping):  # an interval that ends where the other starts, or overlaps it
        assert check_finding({"faster": ["f", other.label]}, [fast, other])[0] == "cannot tell"
        assert check_finding({"faster": [other.label, "f"]}, [fast, other])[0] == "cannot tell"
    outlier = _solving("x", [100.0, 100.0, 100.0, 100.0, 5000.0])  # the median's interval, not the IQM's
    assert check_finding({"faster": ["x", "s"]}, [outlier, slow])[1].startswith("x 100 [100, 5,000] vs s")


def test_too_few_or_unfinished_runs_are_listed():
    waiting = [VariantStats(label, [_run(label, 0, 250.0, math.inf)], 3) for label in "pqrstu"]
    verdict, evidence = check_finding({"best": ["p"]}, waiting)
    assert (verdict, evidence) == ("cannot tell", "not every variant has finished its runs (p: 1 of 3, q: 1 of 3, "
                                                  "r: 1 of 3, s: 1 of 3 and more)")
    assert check_finding({"best": ["p"]}, waiting[:5])[1].endswith("s: 1 of 3 and more)")
    assert check_finding({"best": ["p"]}, waiting[:4])[1].endswith("s: 1 of 3)")
    assert check_finding({"solved": ["p", "q"]}, waiting) == (
        "cannot tell", "a verdict needs at least 3 seeds per variant (p: 1, q: 1); rerun with --seeds 3 or more; "
                       "what the runs there are show: 2 of 2 tested runs at or above 200")
    few = _variants_of({"d": [(None, math.inf), (200.0, math.inf)]})
    assert check_finding({"solved": ["d"]}, few)[1].endswith("1 of 1 tested runs at or above 200, and 1 diverged")
    assert check_finding({"never_solved": ["d"]}, few)[1].endswith(
        "what the runs there are show: 1 of 2 runs never reached 200, in training or the test (1 diverged)")
    assert check_finding({"never_solved": ["p"]}, waiting)[1].endswith(
        "what the runs there are show: 0 of 1 runs never reached 200, in training or the test")  # none diverged
    assert check_finding({"better": ["p", "q"]}, waiting) == (  # what the runs show: only for solved, never_solved
        "cannot tell", "a verdict needs at least 3 seeds per variant (p: 1, q: 1); rerun with --seeds 3 or more")
    assert check_finding({"better": ["y", "z"]}, few) == ("cannot tell", "no completed runs of y, z")


def _run_dir(where: Path, agent: dict, rewards: list[float]) -> Path:
    """A run's test.json and episodes.csv as a training writes them; episode i ends at env step
    10 (i + 1), at wall second (i + 1) / 2."""
    where.mkdir(parents=True)
    (where / rundir.TEST).write_text(json.dumps({"agents": [agent]}))
    rows = [f"0,{i},{10 * (i + 1)},{r},10,0.1,,0,{(i + 1) / 2}\n" for i, r in enumerate(rewards)]
    (where / rundir.EPISODES).write_text(",".join(rundir.EPISODE_COLUMNS) + "\n" + "".join(rows))
    return where


def test_a_run_reads_back_its_test_its_solve_and_its_last_100_episodes(tmp_path: Path):
    """100 episodes of 200, then 20 of 100: the 100-episode mean first reaches 200 at episode 100
    (env step 1,000); the last 100 average (80 x 200 + 20 x 100) / 100 = 180."""
    agent = {"mean": 231.5, "rewards": [[230.0, 233.0]], "env_steps": 1200}
    run = load_run(_run_dir(tmp_path / "r1", agent, [200.0] * 100 + [100.0] * 20), 7)
    assert (run.id, run.seed, run.test_mean, run.test_rewards, run.env_steps) == ("r1", 7, 231.5, [[230.0, 233.0]],
                                                                                    1200)
    assert (run.solve_episode, run.solve_steps, run.last100, run.window, run.wall_s) == (100.0, 1000.0, 180.0, 100,
                                                                                          60.0)
    np.testing.assert_array_equal(run.episode_steps, 10 * np.arange(1, 121))
    assert not run.diverged
    just = load_run(_run_dir(tmp_path / "r2", {"mean": 1.0}, [200.0] * 99 + [300.0]), 0)  # exactly 100 episodes
    assert (just.solve_episode, just.test_rewards, just.env_steps, just.window) == (100.0, [], 0, 100)
    short = load_run(_run_dir(tmp_path / "r3", {"mean": 1.0}, [250.0] * 99), 0)  # never 100 episodes: never solved
    assert math.isinf(short.solve_episode) and math.isinf(short.solve_steps) and short.window == 99
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a run without episodes reads back without a warning
        diverged = load_run(_run_dir(tmp_path / "r4", {"mean": 5.0, "diverged": True}, []), 0)
    assert diverged.diverged and diverged.test_mean is None and math.isnan(diverged.last100)
    assert math.isnan(diverged.wall_s) and len(diverged.train_rewards) == 0 and diverged.window == 0


def test_numbers_in_words():
    assert [num_text(x) for x in (None, math.nan, -math.inf, math.inf, 0.0, -0.04, 12.345)] == [
        "–", "–", "none", "never", "0.0", "-0.0", "12.3"]


def test_a_winner_is_named_or_the_reason_none_is_given():
    assert rank([VariantStats("a", [], 3)]) == (None, "no completed runs yet")
    top, others = _same("top", 300.0), [_same(label, 290.0) for label in "bcde"]
    assert rank([top, _same("low", 100.0)]) == (top, "")
    # equal IQMs are listed faster first (the median solve breaks the tie in the ranking)
    slow, fast = _solving("slow", [500.0, 500.0, 500.0]), _solving("fast", [100.0, 100.0, 100.0])
    assert rank([slow, fast]) == (None, "fast, slow are tied at a test IQM of 250.0")
    spread = _variants_of({"top": [(280.0, math.inf), (300.0, math.inf), (320.0, math.inf)]})[0]  # [280, 320]
    touching = _same("t", 280.0)  # an interval that ends where the top's starts overlaps it
    assert rank([spread, touching]) == (None, "the highest, top: IQM 300.0 [280.0, 320.0], overlaps "
                                              "t: IQM 280.0 [280.0, 280.0]")
    near = [_same(label, 285.0 - i) for i, label in enumerate("bcd")]
    three = ("the highest, top: IQM 300.0 [280.0, 320.0], overlaps b: IQM 285.0 [285.0, 285.0], "
             "c: IQM 284.0 [284.0, 284.0], d: IQM 283.0 [283.0, 283.0]")
    assert rank([spread, *near]) == (None, three)
    assert rank([spread, *near, _same("e", 282.0)]) == (None, three + " and more")
    assert rank([top, *others])[0] is top


def test_the_median_solve_counts_episodes_or_env_steps():
    v = _solving("a", [200.0, 300.0, 400.0, math.inf])
    assert (v.median_solve(), v.median_solve("episodes"), v.median_solve("env_steps")) == (350.0, 350.0, 105_000.0)
    assert VariantStats("none", [], 3).median_solve() == math.inf
    assert list(_variants_of({"d": [(None, math.inf), (250.0, math.inf)]})[0].test) == [250.0]


def test_runs_alike_from_their_first_training_episode():
    one = _run("a", 0, 100.0, math.inf)
    one.train_rewards, one.episode_steps = np.array([5.0]), np.array([300])
    other = _run("b", 0, 100.0, math.inf)
    other.train_rewards, other.episode_steps = np.array([5.0]), np.array([300])
    assert alike(one, other)
    assert not alike(_run("c", 0, 100.0, math.inf), _run("d", 0, 100.0, math.inf))  # no training episodes
