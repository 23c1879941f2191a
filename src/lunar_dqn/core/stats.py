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
    """Percentile bootstrap interval of ``statistic`` over ``values`` (one value per seed); a function
    of the values alone, not of their order (they are sorted before they are resampled)."""
    import numpy as np

    x = np.sort(np.asarray(values, dtype=np.float64).ravel())
    if len(x) < 2:
        return (float("nan"), float("nan"))
    gen = np.random.default_rng(seed)
    picks = gen.integers(0, len(x), size=(resamples, len(x)))
    stats = np.array([statistic(x[row]) for row in picks])
    alpha = (1 - confidence) / 2
    return float(np.quantile(stats, alpha)), float(np.quantile(stats, 1 - alpha))


# ---------------------------------------------------------------------------------------------
# "solved": one threshold and one verdict for every place that decides it

SOLVED_AT = 200.0         # LunarLander's reward_threshold; the threshold of an env that has none
PAPER_TEST = (10, 100)    # the paper's test: trials x greedy episodes
MEAN_WINDOW = 100         # episodes in the training mean the paper reports (and its early stop watches)


def solved_threshold(env_id: str) -> float:
    """The mean test reward at which ``env_id`` counts as solved: its Gymnasium spec's
    ``reward_threshold`` (200 for LunarLander-v3, 475 for CartPole-v1), else :data:`SOLVED_AT`."""
    import gymnasium as gym

    try:
        threshold = gym.spec(env_id).reward_threshold
    except gym.error.Error:
        threshold = None
    return SOLVED_AT if threshold is None else float(threshold)


def solved_text(test: dict) -> str:
    """``yes`` / ``no`` for a test summary (``solved``, ``trials``, ``episodes_per_trial``), with a
    warning when the test was smaller than the paper's, e.g. ``yes (from 5 episodes only; the
    paper's test is 10 x 100)``."""
    verdict = "yes" if test["solved"] else "no"
    trials, episodes = int(test["trials"]), int(test["episodes_per_trial"])
    if trials * episodes >= PAPER_TEST[0] * PAPER_TEST[1]:
        return verdict
    return (f"{verdict} (from {trials * episodes:,} episode{'s' if trials * episodes != 1 else ''} only; the "
            f"paper's test is {PAPER_TEST[0]} x {PAPER_TEST[1]})")
