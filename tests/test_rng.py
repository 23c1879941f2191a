"""Counter-based random numbers: pure, in range, roughly uniform, streams independent."""

from __future__ import annotations

import numpy as np

from lunar_dqn import rng


def test_pure_function_of_its_arguments():
    a = rng.uniform(7, rng.REPLAY, np.arange(1000))
    assert np.array_equal(a, rng.uniform(7, rng.REPLAY, np.arange(1000)))
    assert not np.array_equal(a, rng.uniform(8, rng.REPLAY, np.arange(1000)))
    assert not np.array_equal(a, rng.uniform(7, rng.EXPLORE_COIN, np.arange(1000)))


def test_ranges_and_uniformity():
    u = rng.uniform(1, rng.EXPLORE_COIN, np.arange(200_000))
    assert u.min() >= 0 and u.max() < 1
    counts = np.histogram(u, bins=10, range=(0, 1))[0]
    assert np.all(np.abs(counts - 20_000) < 4 * np.sqrt(20_000))
    ints = rng.integers(4, 3, rng.EXPLORE_ACTION, np.arange(40_000))
    assert set(np.unique(ints)) == {0, 1, 2, 3}
    assert np.all(np.abs(np.bincount(ints) - 10_000) < 400)
