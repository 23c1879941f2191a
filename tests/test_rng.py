"""Counter-based random numbers: pure, in range, roughly uniform, streams independent."""

from __future__ import annotations

import numpy as np

from lunar_dqn.core import rng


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


def test_training_evaluation_validation_and_test_seeds_are_disjoint():
    from lunar_dqn.core.envs import train_episode_seed
    from lunar_dqn.core.evaluate import eval_seeds, test_seeds, validation_seeds

    training = np.array([train_episode_seed(agent, episode) for agent in (0, 1, 23, 1000, 2**31)
                         for episode in range(0, 20_000, 7)])
    evaluation = eval_seeds(10_000)
    validation = validation_seeds(10_000)
    tests = np.concatenate([test_seeds(10, 100, seed).ravel() for seed in range(20)])
    ranges = [("training", training), ("evaluation", evaluation), ("validation", validation), ("test", tests)]
    for i, (name_a, a) in enumerate(ranges):
        for name_b, b in ranges[i + 1:]:
            assert a.max() < b.min(), f"{name_a} seeds reach into {name_b} seeds"
    assert len(np.unique(tests)) == len(tests)  # the 20 test seed sets do not overlap each other either
    # where the ranges end: an evaluation or validation of up to 2**27 episodes stays in its range
    assert training.max() < rng.TRAIN_SEED_LIMIT <= evaluation.min()
    assert eval_seeds(1)[0] + 2**27 <= validation_seeds(1)[0]
    assert validation_seeds(1)[0] + 2**27 <= test_seeds(1, 1, 0)[0, 0]


def test_a_block_equals_the_values_one_at_a_time():
    seeds = np.array([3, 7, 2**31 + 5])
    coin = rng.Block(seeds, rng.EXPLORE_COIN, length=16, convert=rng.to_uniform)
    action = rng.Block(seeds, rng.EXPLORE_ACTION, length=16, convert=lambda raw: rng.to_integers(raw, 4))
    replay = rng.Block(seeds, rng.REPLAY, length=16, index=np.arange(5))
    counters = np.array([0, 9, 1001])  # agents' counters differ (and start at an odd one, as after a resume)
    for _ in range(40):  # across block boundaries
        assert np.array_equal(coin(counters), rng.uniform(seeds, rng.EXPLORE_COIN, counters))
        assert np.array_equal(action(counters), rng.integers(4, seeds, rng.EXPLORE_ACTION, counters))
        counters = counters + np.array([1, 1, 3])
    for start in (0, 13, 15, 40):  # G = 3 counters per agent at once, spanning a block's end
        g = start + np.arange(3)[:, None] + np.array([0, 2, 7])  # (G, K)
        assert np.array_equal(replay(g), rng.bits(seeds[:, None], rng.REPLAY, g[..., None], np.arange(5)))
    assert np.array_equal(replay(np.array([0, 0, 0])), rng.bits(seeds[:, None], rng.REPLAY, 0, np.arange(5)))
    # more counters at once than a block holds (a learning phase of more gradient steps than the
    # replay block's length): the same values, evaluated directly, and the block still works after
    wide = np.arange(40)[:, None] + np.array([0, 2, 7])  # (40, K), a span of 40 > 16
    assert np.array_equal(replay(wide), rng.bits(seeds[:, None], rng.REPLAY, wide[..., None], np.arange(5)))
    assert np.array_equal(coin(wide), rng.uniform(seeds, rng.EXPLORE_COIN, wide))
    assert np.array_equal(replay(g), rng.bits(seeds[:, None], rng.REPLAY, g[..., None], np.arange(5)))


def test_training_episode_seeds_stay_below_the_limit_by_construction(monkeypatch):
    # The bound is arithmetic, not sampled: a training episode's seed is the agent's 64 random bits
    # for that episode reduced modulo TRAIN_SEED_LIMIT, so it lies in [0, TRAIN_SEED_LIMIT) whatever
    # the bits are. Check that identity on real draws, then feed the reduction the bits that give
    # its largest results (every residue's top: L - 1, 2**64 - 1, k*L - 1) and the smallest.
    from lunar_dqn.core import envs

    limit = rng.TRAIN_SEED_LIMIT
    assert limit & (limit - 1) == 0 and limit <= rng.EVAL_SEED_BASE < rng.TEST_SEED_BASE  # a power of 2
    for agent in (0, 1, 2**31, 2**62):
        episodes = np.arange(0, 5000, 37)
        drawn = np.array([envs.train_episode_seed(agent, int(e)) for e in episodes])
        assert np.array_equal(drawn, (rng.bits(agent, rng.EPISODE_SEED, episodes) % np.uint64(limit)).astype(np.int64))
    extremes = np.array([0, 1, limit - 1, limit, limit + 1, 2 * limit - 1, 2**63 - 1, 2**63, 2**64 - 1],
                        dtype=np.uint64)
    for bits in extremes:
        monkeypatch.setattr(rng, "bits", lambda *args, _b=bits: np.asarray(_b, dtype=np.uint64))
        seed = envs.train_episode_seed(0, 0)
        assert 0 <= seed < limit, f"bits {int(bits)} give seed {seed}"
    monkeypatch.setattr(rng, "bits", lambda *args: np.asarray(2**64 - 1, dtype=np.uint64))
    assert envs.train_episode_seed(0, 0) == limit - 1  # the bound is reached, not just respected


MASK = 2**64 - 1


def _splitmix64_finaliser(z: int) -> int:
    """SplitMix64's finaliser in Python integers, by its published constants."""
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def _bits_by_hand(seed: int, stream: int, counter: int, index: int) -> int:
    golden = 0x9E3779B97F4A7C15
    x = _splitmix64_finaliser((seed * golden + stream) & MASK)
    x = _splitmix64_finaliser(x ^ ((counter * golden) & MASK))
    return _splitmix64_finaliser(x ^ ((index * golden + 0x632BE59BD9B4E019) & MASK))


def test_every_stream_is_splitmix64_of_seed_stream_counter_and_index_bit_for_bit():
    """The numbers themselves are pinned: every committed run (docs/reproduction/) is a function of
    them, so a changed shift, constant or combination would change every run."""
    seeds, counters, indices = [0, 1, 7, 2**31 + 5, 2**40], [0, 1, 2**20 + 3, 2**33], [0, 1, 63]
    for stream in (rng.EXPLORE_COIN, rng.REPLAY, rng.EVAL_ACTION):
        got = rng.bits(np.array(seeds)[:, None, None], stream, np.array(counters)[None, :, None],
                       np.array(indices)[None, None, :])
        want = [[[_bits_by_hand(s, stream, c, i) for i in indices] for c in counters] for s in seeds]
        assert got.tolist() == want, stream


def test_uniform_and_integers_are_the_bits_of_their_own_index():
    counters, index = np.arange(5)[:, None], np.arange(8)
    raw = rng.bits(3, rng.REPLAY, counters, index)
    assert np.array_equal(rng.uniform(3, rng.REPLAY, counters, index), (raw >> np.uint64(11)) / 2.0**53)
    assert np.array_equal(rng.integers(10, 3, rng.REPLAY, counters, index), (raw % np.uint64(10)).astype(np.int64))
    assert len(np.unique(rng.integers(2**40, 3, rng.REPLAY, 0, index))) == 8  # each index its own number
