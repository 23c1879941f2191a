"""The statistics every report uses: the interquartile mean and the bootstrap interval over seeds."""

from __future__ import annotations

import numpy as np
import pytest

from lunar_dqn.core.stats import SOLVED_AT, bootstrap_ci, iqm, solved_text, solved_threshold


def test_iqm_is_the_mean_of_the_middle_half_with_fractional_boundaries():
    assert iqm(np.array([1.0, 2.0, 3.0, 4.0])) == 2.5           # the middle two
    assert iqm(np.array([0.0, 0.0, 10.0, 10.0, 1000.0, -1000.0, 5.0, 5.0])) == 5.0
    # n = 5: [1.25, 3.75] of the sorted values: 0.75 of x1, all of x2, 0.75 of x3
    assert np.isclose(iqm(np.array([-100.0, 1.0, 2.0, 3.0, 100.0])), (0.75 * 1 + 2 + 0.75 * 3) / 2.5)


def test_the_iqm_of_one_value_is_that_value_and_of_none_is_nan():
    assert iqm(np.array([7.0])) == 7.0
    assert np.isnan(iqm(np.array([])))


def test_a_95_percent_interval_of_the_mean_spans_about_plus_minus_1_96_standard_errors():
    values = np.arange(20, dtype=float)
    lo, hi = bootstrap_ci(values, statistic=np.mean)
    se = values.std() / np.sqrt(len(values))  # the bootstrap's own standard error (population std)
    assert lo < values.mean() < hi
    assert np.isclose(hi - lo, 2 * 1.96 * se, rtol=0.08)      # a 90% interval would be 2 x 1.64 se
    assert np.isclose((lo + hi) / 2, values.mean(), atol=0.1 * se)
    lo90, hi90 = bootstrap_ci(values, statistic=np.mean, confidence=0.9)
    assert lo < lo90 < hi90 < hi
    assert np.isnan(bootstrap_ci(np.array([3.0]))).all()       # one seed: no interval


def test_two_seeds_have_an_interval_between_them():
    # the means of two values resampled: 0, 0.5 or 1, each end a quarter of the time
    assert bootstrap_ci(np.array([0.0, 1.0]), statistic=np.mean) == (0.0, 1.0)


def test_the_interval_is_reproducible_from_its_seed_and_defaults_to_2000_resamples_of_seed_0():
    values = np.array([3.0, 10.0, 11.0, 40.0, 41.0, 90.0, 120.0])
    default = bootstrap_ci(values)
    assert default == bootstrap_ci(values) == bootstrap_ci(values, resamples=2000, seed=0)
    assert default != bootstrap_ci(values, seed=1) and default != bootstrap_ci(values, resamples=2001)


def test_the_interval_depends_on_the_values_not_their_order():
    # these five seeds' 2.5% quantile was 200.1 in this order and 197.7 reversed: "solved" holds or
    # cannot tell by the order the runs were listed in
    values = np.array([195.0, 204.0, 212.0, 246.0, 243.0])
    interval = bootstrap_ci(values)
    for order in ([4, 3, 2, 1, 0], [2, 0, 4, 1, 3], [0, 1, 2, 4, 3]):
        assert bootstrap_ci(values[order]) == interval
    assert bootstrap_ci(values[::-1], statistic=np.median) == bootstrap_ci(values, statistic=np.median)


def test_the_interval_counts_in_float64_whatever_the_values_dtype():
    # 20 x 5000 overflows float16 (at most 65504); the statistic sees the values as float64
    values = np.full(20, 5000, dtype=np.float16)
    assert bootstrap_ci(values, statistic=np.sum) == (100_000.0, 100_000.0)


def test_the_threshold_is_the_envs_own():
    assert solved_threshold("LunarLander-v3") == 200.0
    assert solved_threshold("CartPole-v1") == 475.0
    assert solved_threshold("Acrobot-v1") == -100.0  # a negative threshold is the env's too
    assert solved_threshold("Pendulum-v1") == SOLVED_AT == 200.0  # no reward_threshold: the fallback
    assert solved_threshold("NoSuchEnv-v0") == SOLVED_AT


@pytest.mark.parametrize(("trials", "episodes", "text"), [
    (10, 100, "{}"), (20, 100, "{}"), (100, 10, "{}"),
    (1, 5, "{} (from 5 episodes only; the paper's test is 10 x 100)"),
    (1, 2, "{} (from 2 episodes only; the paper's test is 10 x 100)"),
    (2, 1, "{} (from 2 episodes only; the paper's test is 10 x 100)"),
    (2, 2, "{} (from 4 episodes only; the paper's test is 10 x 100)"),
    (1, 1, "{} (from 1 episode only; the paper's test is 10 x 100)"),
    (9, 111, "{} (from 999 episodes only; the paper's test is 10 x 100)"),
])
def test_solved_warns_below_the_papers_test_size(trials: int, episodes: int, text: str):
    assert solved_text({"solved": True, "trials": trials, "episodes_per_trial": episodes}) == text.format("yes")
    assert solved_text({"solved": False, "trials": trials, "episodes_per_trial": episodes}) == text.format("no")
