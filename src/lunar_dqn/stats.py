"""Honest summaries over seeds: interquartile mean and a bootstrap confidence interval."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # numpy loads on use: the command line's --help imports this module (via tune)
    import numpy as np


def iqm(values: np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50% of the sorted values, where the quartile
    boundaries cut values fractionally (rliable's definition: trim 25% from each end, weighting
    the boundary samples by the fraction that lies inside)."""
    import numpy as np

    x = np.sort(np.asarray(values, dtype=np.float64).ravel())
    n = len(x)
    if n == 0:
        return float("nan")
    lo, hi = 0.25 * n, 0.75 * n
    # weight of sample i = length of [i, i+1] ∩ [lo, hi]
    edges = np.arange(n)
    weights = np.clip(np.minimum(edges + 1, hi) - np.maximum(edges, lo), 0.0, 1.0)
    return float((weights * x).sum() / weights.sum())


def bootstrap_ci(values: np.ndarray, statistic=iqm, confidence: float = 0.95, resamples: int = 2000,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` over ``values`` (one value per seed)."""
    import numpy as np

    x = np.asarray(values, dtype=np.float64).ravel()
    if len(x) < 2:
        return (float("nan"), float("nan"))
    gen = np.random.default_rng(seed)
    picks = gen.integers(0, len(x), size=(resamples, len(x)))
    stats = np.array([statistic(x[row]) for row in picks])
    alpha = (1 - confidence) / 2
    return float(np.quantile(stats, alpha)), float(np.quantile(stats, 1 - alpha))
