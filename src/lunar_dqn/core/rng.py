"""Counter-based random numbers: a pure function of (seed, stream, counter, index).

Each agent draws its exploration coins, random actions, replay indices and episode seeds from
its own seed and counters only, so its run is the same whatever population it shares, and a
checkpoint needs no generator state (the counters are the state). The mixer is SplitMix64's
finaliser, vectorised in NumPy ``uint64`` (wrapping arithmetic).
"""

from __future__ import annotations

from collections.abc import Callable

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
    return to_uniform(bits(seed, stream, counter, index))


def to_uniform(raw: np.ndarray) -> np.ndarray:
    """Floats in [0, 1) (53-bit) from 64 random bits each."""
    return (raw >> np.uint64(11)).astype(np.float64) / float(2**53)


def integers(high: np.ndarray | int, seed: np.ndarray | int, stream: int,
             counter: np.ndarray | int, index: np.ndarray | int = 0) -> np.ndarray:
    """Integers in [0, high) as int64 (modulo bias below 2**-30 for high < 2**34)."""
    return to_integers(bits(seed, stream, counter, index), high)


def to_integers(raw: np.ndarray, high: np.ndarray | int) -> np.ndarray:
    """Integers in [0, high) as int64 from 64 random bits each."""
    return (raw % np.asarray(high, dtype=np.uint64)).astype(np.int64)


class Block:
    """One stream's values for a block of counters per agent, so that a tick reads arrays.

    ``block(counters)`` equals ``convert(bits(seeds, stream, counters, index))`` (the pure
    function, evaluated ``length`` counters ahead per agent and refilled when a counter leaves
    the block; counters that span more than a block are evaluated directly). ``counters`` is
    ``(K,)`` or ``(G, K)``; the result is ``(*counters.shape, *index.shape)``.

    Args:
        seeds: the agents' seeds ``(K,)``.
        stream: which stream (``EXPLORE_COIN``, ``REPLAY``, ...).
        length: counters per block.
        index: the index axis (e.g. ``np.arange(batch)``), or None for one value per counter.
        convert: maps the bits ``(K, length, *index.shape)`` to the values kept (e.g. floats).
    """

    def __init__(self, seeds: np.ndarray, stream: int, length: int = 1024, index: np.ndarray | None = None,
                 convert: Callable[[np.ndarray], np.ndarray] | None = None):
        self.seeds = np.asarray(seeds, dtype=np.int64)
        self.stream, self.length = stream, length
        self.index = None if index is None else np.asarray(index)
        self.convert = convert
        self.base = np.full(len(self.seeds), -(2**62), dtype=np.int64)  # no block yet
        self.values: np.ndarray | None = None
        self._agents = np.arange(len(self.seeds))

    def _fill(self, agents: np.ndarray, base: np.ndarray) -> None:
        extra = () if self.index is None else (1,) * self.index.ndim  # the index axes
        counters = (base[:, None] + np.arange(self.length)).reshape(len(agents), self.length, *extra)
        raw = bits(self.seeds[agents].reshape(-1, 1, *extra), self.stream, counters,
                   0 if self.index is None else self.index)
        values = raw if self.convert is None else self.convert(raw)
        if self.values is None:
            self.values = np.empty((len(self.seeds), *values.shape[1:]), values.dtype)
        self.values[agents] = values
        self.base[agents] = base

    def __call__(self, counters: np.ndarray) -> np.ndarray:
        offset = counters - self.base
        if offset.min() < 0 or offset.max() >= self.length:  # some agent left its block: refill it
            low = counters if counters.ndim == 1 else counters.min(axis=0)
            high = counters if counters.ndim == 1 else counters.max(axis=0)
            if np.any(high - low >= self.length):  # wider than a block: these counters directly
                extra = () if self.index is None else (1,) * self.index.ndim
                raw = bits(self.seeds.reshape(-1, *extra), self.stream, counters.reshape(*counters.shape, *extra),
                           0 if self.index is None else self.index)
                return raw if self.convert is None else self.convert(raw)
            stale = np.nonzero((low < self.base) | (high >= self.base + self.length))[0]
            self._fill(stale, low[stale])
            offset = counters - self.base
        return self.values[self._agents, offset]
