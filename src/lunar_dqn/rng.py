"""Counter-based random numbers: a pure function of (seed, stream, counter, index).

Each agent draws its exploration coins, random actions, replay indices and episode seeds from
its own seed and counters only, so its run is the same whatever population it shares, and a
checkpoint needs no generator state (the counters are the state). The mixer is SplitMix64's
finaliser, vectorised in NumPy ``uint64`` (wrapping arithmetic).
"""

from __future__ import annotations

import numpy as np

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)

# Streams: one per use, so no two uses ever share numbers.
EXPLORE_COIN = 1
EXPLORE_ACTION = 2
REPLAY = 3
EPISODE_SEED = 4
EVAL_COIN = 5
EVAL_ACTION = 6

# Environment seeds: training draws below TRAIN_SEED_LIMIT; evaluations and the test use fixed
# seeds at or above it, so the agent is always evaluated on episodes it never trained on.
TRAIN_SEED_LIMIT = 2**30
EVAL_SEED_BASE = 2**30
TEST_SEED_BASE = 2**30 + 2**28


def _mix(x: np.ndarray) -> np.ndarray:
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))


def bits(seed: np.ndarray | int, stream: int, counter: np.ndarray | int,
         index: np.ndarray | int = 0) -> np.ndarray:
    """64 random bits per element of the broadcast of ``seed``, ``counter`` and ``index``."""
    with np.errstate(over="ignore"):
        s = np.asarray(seed, dtype=np.uint64)
        c = np.asarray(counter, dtype=np.uint64)
        i = np.asarray(index, dtype=np.uint64)
        x = _mix(s * _GOLDEN + np.uint64(stream))
        x = _mix(x ^ (c * _GOLDEN))
        return _mix(x ^ (i * _GOLDEN + np.uint64(0x632BE59BD9B4E019)))


def uniform(seed: np.ndarray | int, stream: int, counter: np.ndarray | int,
            index: np.ndarray | int = 0) -> np.ndarray:
    """Floats in [0, 1) (53-bit), shaped like the broadcast of the arguments."""
    return (bits(seed, stream, counter, index) >> np.uint64(11)).astype(np.float64) / float(2**53)


def integers(high: np.ndarray | int, seed: np.ndarray | int, stream: int,
             counter: np.ndarray | int, index: np.ndarray | int = 0) -> np.ndarray:
    """Integers in [0, high) as int64 (modulo bias below 2**-30 for high < 2**34)."""
    return (bits(seed, stream, counter, index) % np.asarray(high, dtype=np.uint64)).astype(np.int64)
