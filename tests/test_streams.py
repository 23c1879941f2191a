"""Each random stream's identity (issue 30): which stream each use reads, with which counter, and
that no two uses share numbers; and the block reader at the edges of its span."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import TINY

from lunar_dqn.config import make_config
from lunar_dqn.core import rng

STREAMS = {name: getattr(rng, name) for name in ("EXPLORE_COIN", "EXPLORE_ACTION", "REPLAY", "EPISODE_SEED",
                                                   "EVAL_COIN", "EVAL_ACTION")}


def test_no_two_uses_share_a_stream_or_numbers():
    assert len(set(STREAMS.values())) == len(STREAMS), STREAMS
    counters = np.arange(5000)
    for seed in (0, 1, 2**30 + 7):  # a training agent's seed, and an evaluation episode's
        drawn = np.concatenate([rng.bits(seed, stream, counters) for stream in STREAMS.values()])
        assert len(np.unique(drawn)) == len(drawn), f"two streams share numbers for seed {seed}"
    # and the same stream of two seeds: disjoint as well
    both = np.concatenate([rng.bits(seed, rng.REPLAY, counters, np.arange(4)[:, None]).ravel() for seed in (3, 4)])
    assert len(np.unique(both)) == len(both)


@pytest.mark.parametrize("span", [1, 15, 16, 17, 31, 32, 33])
def test_a_block_reads_counters_spanning_up_to_and_past_one_block(span: int):
    # G counters per agent at once whose span (max - min) is 16 = the block's length exactly, one
    # less or one more: the values are those of the pure function, then and afterwards
    seeds = np.array([3, 11])
    block = rng.Block(seeds, rng.REPLAY, length=16, index=np.arange(3))
    coin = rng.Block(seeds, rng.EXPLORE_COIN, length=16, convert=rng.to_uniform)
    for start in (0, 5, 100):
        counters = start + np.array([0, span])[:, None] + np.array([0, 9])  # (G=2, K=2): min and max per agent
        counters = np.concatenate([counters, counters[:1] + span // 2])  # a middle one too
        want = rng.bits(seeds[:, None], rng.REPLAY, counters[..., None], np.arange(3))
        assert np.array_equal(block(counters), want), (span, start)
        assert np.array_equal(coin(counters), rng.uniform(seeds, rng.EXPLORE_COIN, counters)), (span, start)
        one = start + np.array([1, 2])
        assert np.array_equal(block(one), rng.bits(seeds[:, None], rng.REPLAY, one[:, None], np.arange(3)))


def test_evaluation_exploration_reads_the_evaluation_streams_of_the_episode_seed():
    from lunar_dqn.core.evaluate import explore

    seed, steps, epsilon = 2**30 + 5, np.arange(400), 0.5
    got = np.array([explore(9, seed, int(t), epsilon, 4) for t in steps])
    coin = rng.uniform(seed, rng.EVAL_COIN, steps) < epsilon
    want = np.where(coin, rng.integers(4, seed, rng.EVAL_ACTION, steps), 9)
    assert np.array_equal(got, want)
    assert 100 < coin.sum() < 300  # both branches taken


def _differing_population() -> list:
    base = dict(TINY, env_steps=700, learning_starts=100, eval_every=0, checkpoint_every=0, test_episodes=1,
                env_kwargs={"max_episode_steps": 50})
    return [make_config("default", overrides={**base, "seed": 5}),
            make_config("default", overrides={**base, "seed": 9, "epsilon_start": 0.6, "epsilon_min": 0.3,
                                              "epsilon_fraction": 0.5, "env_steps": 600, "gradient_steps": 3,
                                              "train_every": 2})]


def test_training_reads_each_stream_with_its_own_counter(tmp_path: Path):
    """Every action, replay batch and episode reset of a population whose agents differ, against
    the pure functions of (agent seed, stream, counter): the coin and the random action at the
    agent's env step, replay indices at its gradient-step count, reset seeds at its episode."""
    from lunar_dqn.core.envs import TrainEnvs
    from lunar_dqn.training.trainer import Trainer

    configs = _differing_population()
    (tmp_path / "run").mkdir()  # the caller takes the run directory (rundir.claimed); here, a bare one
    trainer = Trainer(configs, tmp_path / "run", fresh=True)
    seeds = np.array([c.seed for c in configs])
    ticks, batches, resets = [], [], {0: [], 1: []}
    greedy_of, step_of, indices_of = trainer.acting.greedy, trainer.envs.step, trainer.memory.indices

    def greedy(obs):
        out = greedy_of(obs)  # (K,) or, where envs are an axis, (K, E) with E = 1 here
        ticks.append({"steps": trainer.state.env_steps.copy(), "active": trainer.state.active.copy(),
                      "greedy": np.asarray(out).reshape(len(configs), -1)[:, 0].copy()})
        return out

    def step(agents, actions):
        ticks[-1]["actions"] = actions.copy()
        return step_of(agents, actions)

    def indices(bits):
        counters = trainer.state.updates + np.arange(bits.shape[0])[:, None]  # (G, K), before this phase's count
        assert np.array_equal(bits, rng.bits(seeds[:, None], rng.REPLAY, counters[..., None],
                                             np.arange(bits.shape[-1])))
        batches.append(counters)
        return indices_of(bits)

    for k, env in enumerate(trainer.envs.envs):
        reset_of = env.reset

        def reset(*, seed, _k=k, _reset=reset_of, **kwargs):
            resets[_k].append(seed)
            return _reset(seed=seed, **kwargs)

        env.reset = reset
    trainer.acting.greedy, trainer.envs.step, trainer.memory.indices = greedy, step, indices
    assert isinstance(trainer.envs, TrainEnvs)
    result = trainer.run(None)
    assert result.env_steps == [700, 600] and batches
    explored = np.zeros(2, int)
    for tick in ticks:
        t, live = tick["steps"], np.nonzero(tick["active"])[0]
        epsilon = np.array([c.epsilon_start + (c.epsilon_min - c.epsilon_start)
                            * min(t[k] / (c.epsilon_fraction * c.env_steps), 1.0) for k, c in enumerate(configs)])
        coin = rng.uniform(seeds, rng.EXPLORE_COIN, t) < epsilon
        want = np.where(coin, rng.integers(4, seeds, rng.EXPLORE_ACTION, t), tick["greedy"])
        assert np.array_equal(tick["actions"], want[live]), t
        explored += coin & tick["active"]
    assert np.all(explored > 50) and np.all(explored < np.array([700, 600]) - 50)  # both branches, each agent
    for k in range(2):  # one reset per episode, each from the agent's EPISODE_SEED stream at its episode
        episodes = np.arange(len(resets[k]))
        assert resets[k] == rng.integers(rng.TRAIN_SEED_LIMIT, seeds[k], rng.EPISODE_SEED, episodes).tolist()
        assert len(resets[k]) >= result.episodes[k]
