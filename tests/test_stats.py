"""The statistics every report uses: the interquartile mean and the bootstrap interval over seeds."""

from __future__ import annotations

import numpy as np

from lunar_dqn.core.stats import bootstrap_ci, iqm


def test_iqm_is_the_mean_of_the_middle_half_with_fractional_boundaries():
    assert iqm(np.array([1.0, 2.0, 3.0, 4.0])) == 2.5           # the middle two
    assert iqm(np.array([0.0, 0.0, 10.0, 10.0, 1000.0, -1000.0, 5.0, 5.0])) == 5.0
    # n = 5: [1.25, 3.75] of the sorted values: 0.75 of x1, all of x2, 0.75 of x3
    assert np.isclose(iqm(np.array([-100.0, 1.0, 2.0, 3.0, 100.0])), (0.75 * 1 + 2 + 0.75 * 3) / 2.5)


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
