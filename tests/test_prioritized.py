"""Prioritized replay (lunar_dqn.core.prioritized): the sum tree against brute force, sampling
probabilities p^α / Σ p^α over many draws, importance weights by their formula and β's annealing,
new transitions at the largest priority, TD errors handed back, the learner's weighted loss; and
in training: deterministic, an agent alone equal to itself in a population, and an exact resume."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import TINY, stop_at_evaluation

import lunar_dqn
from lunar_dqn.config import ConfigError, explain, make_config
from lunar_dqn.core.learner import _loss_and_slope
from lunar_dqn.core.prioritized import PrioritizedMemory, SumTree
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint


def _filled(count: int, capacity: int = 16, agents: int = 1, **kwargs) -> PrioritizedMemory:
    """A memory of ``agents`` agents holding ``count`` one-step transitions each (reward = step)."""
    mem = PrioritizedMemory(agents, capacity, obs_dim=2, seeds=list(range(agents)), batch_size=8, **kwargs)
    every = np.arange(agents)
    for t in range(count):
        mem.add(every, np.full((agents, 2), t, np.float32), np.zeros(agents, np.int64), np.full(agents, t, np.float32),
                np.full((agents, 2), t + 1, np.float32), np.zeros(agents, bool), np.zeros(agents, bool))
    return mem


def _set_priorities(mem: PrioritizedMemory, td: np.ndarray) -> None:
    """Give leaves 0 … len(td) − 1 of agent 0 the TD errors ``td``."""
    mem.update(np.arange(len(td))[None, None], np.asarray(td, np.float32)[None, None], np.ones((1, 1), bool))


def test_the_sum_tree_finds_the_leaf_whose_span_holds_each_prefix_sum():
    tree = SumTree(2, 5)  # 5 leaves: padded to 8
    values = np.array([[0.5, 0.0, 2.0, 1.0, 0.25], [1.0, 1.0, 0.0, 0.0, 3.0]])
    for k in range(2):
        tree.set(np.full(5, k), np.arange(5), values[k])
    assert tree.total.tolist() == [3.75, 5.0]
    tree.set(np.array([0, 0]), np.array([4, 4]), np.array([9.0, 0.75]))  # a leaf twice: the later value
    assert tree.total[0] == pytest.approx(4.25)
    values[0, 4] = 0.75
    rng = np.random.default_rng(0)
    draws = rng.uniform(0, 1, (3, 2, 50)) * tree.total[:, None]
    found = tree.find(draws)
    for k in range(2):
        edges = np.cumsum(values[k])
        want = np.searchsorted(edges, draws[:, k], side="right")
        assert np.array_equal(found[:, k], want)
        assert (values[k][found[:, k]] > 0).all()
    assert tree.find(np.array([[3.9999999999], [5.0 - 1e-12]]).reshape(2, 1)).tolist() == [[4], [4]]


def test_the_sum_trees_two_ways_of_setting_leaves_give_the_same_tree():
    from lunar_dqn.core.prioritized import SCALAR_SET

    rng = np.random.default_rng(1)
    agents, leaves = rng.integers(0, 3, 40), rng.integers(0, 100, 40)  # repeats included
    values = rng.uniform(0, 2, 40)
    together, one_by_one = SumTree(3, 100), SumTree(3, 100)
    assert len(leaves) > SCALAR_SET  # the vectorised path
    together.set(agents, leaves, values)
    for i in range(40):
        one_by_one.set(agents[i:i + 1], leaves[i:i + 1], values[i:i + 1])
    assert np.array_equal(together.tree, one_by_one.tree)
    for k in range(3):
        last = {int(j): v for a, j, v in zip(agents, leaves, values, strict=True) if a == k}
        assert together.total[k] == pytest.approx(sum(last.values()))


def test_sampling_probabilities_are_priority_to_the_alpha_over_their_sum():
    mem = _filled(10, alpha=0.6)
    td = np.array([0.1, 0.5, 1.0, 2.0, 4.0, 0.0, 3.0, 0.2, 1.5, 0.7])
    _set_priorities(mem, td)
    want = (np.abs(td) + mem.eps) ** 0.6
    want /= want.sum()
    counts = np.zeros(10)
    draws = 0
    for c in range(0, 4000, 50):
        leaves = mem.sample(np.arange(c, c + 50)[:, None]).indices  # (50, 1, 8)
        counts += np.bincount(leaves.reshape(-1), minlength=16)[:10]
        draws += leaves.size
    expected = draws * want
    assert counts.sum() == draws  # never a leaf beyond the 10 held
    chi2 = ((counts - expected) ** 2 / expected).sum()
    assert chi2 < 30, (counts, expected)  # 9 degrees of freedom: p < 0.001 at 27.9


def test_importance_weights_follow_their_formula_and_beta_anneals_to_one():
    mem = _filled(10, alpha=0.5, beta=0.4)
    td = np.linspace(0.1, 3.0, 10)
    _set_priorities(mem, td)
    p = (td + mem.eps) ** 0.5
    prob = p / p.sum()
    for fraction, beta in ((None, 0.4), (np.array([0.0]), 0.4), (np.array([0.5]), 0.7), (np.array([1.0]), 1.0),
                           (np.array([3.0]), 1.0)):
        sample = mem.sample(np.array([[7]]), fraction)
        leaves = sample.indices[0, 0]
        w = (10 * prob[leaves]) ** -beta
        np.testing.assert_allclose(sample.weights[0, 0], w / w.max(), rtol=1e-6)
        assert torch.equal(sample.batch["weight"], torch.from_numpy(sample.weights))
        assert sample.batch["reward"][0, 0].tolist() == leaves.astype(np.float32).tolist()  # the rows it names


def test_an_agent_with_nothing_stored_yet_samples_leaf_zero_at_weight_one():
    mem = PrioritizedMemory(2, 16, obs_dim=2, seeds=[0, 1], batch_size=4)
    mem.add(np.array([0]), np.zeros((1, 2), np.float32), np.zeros(1, np.int64), np.zeros(1, np.float32),
            np.zeros((1, 2), np.float32), np.zeros(1, bool), np.zeros(1, bool))  # agent 1 has stored nothing
    sample = mem.sample(np.array([[0, 0]]))
    assert sample.indices[0, 1].tolist() == [0] * 4 and sample.weights[0, 1].tolist() == [1.0] * 4
    assert sample.indices[0, 0].tolist() == [0] * 4  # agent 0's one transition


def test_new_transitions_enter_at_the_largest_priority_so_far():
    mem = _filled(4, alpha=1.0)
    assert mem.sums.leaf(np.zeros(4, int), np.arange(4)).tolist() == [1.0] * 4  # 1 before any TD error
    _set_priorities(mem, [0.5, 3.0, 0.25, 0.1])
    assert mem.max_priority[0] == pytest.approx(3.0 + mem.eps)
    mem.add(np.array([0]), np.zeros((1, 2), np.float32), np.zeros(1, np.int64), np.zeros(1, np.float32),
            np.zeros((1, 2), np.float32), np.zeros(1, bool), np.zeros(1, bool))
    assert mem.sums.leaf(np.array([0]), np.array([4]))[0] == pytest.approx(3.0 + mem.eps)
    # masked-off steps and NaN errors leave priorities alone
    mem.update(np.array([[[0, 1]]]), np.array([[[9.0, np.nan]]], np.float32), np.zeros((1, 1), bool))
    mem.update(np.array([[[1]]]), np.array([[[np.nan]]], np.float32), np.ones((1, 1), bool))
    assert mem.sums.leaf(np.zeros(2, int), np.arange(2)).tolist() == pytest.approx([0.5 + mem.eps, 3.0 + mem.eps])


def test_a_full_ring_gives_the_oldest_transitions_slot_and_priority_to_the_newest():
    mem = _filled(16, capacity=16, alpha=1.0)
    _set_priorities(mem, np.full(16, 0.5))
    mem.add(np.array([0]), np.full((1, 2), 16, np.float32), np.zeros(1, np.int64), np.full(1, 16, np.float32),
            np.full((1, 2), 17, np.float32), np.zeros(1, bool), np.zeros(1, bool))
    leaf0 = mem.sums.leaf(np.array([0]), np.array([0]))[0]
    assert leaf0 == pytest.approx(1.0)  # transition 16 took transition 0's slot, at the largest priority
    assert mem.sums.total[0] == pytest.approx(15 * (0.5 + mem.eps) + 1.0)
    rows = mem.gather(np.array([[0]]))["reward"]
    assert rows.tolist() == [[16.0]]


def test_each_env_ring_has_its_own_leaves_and_an_n_step_window_stays_in_its_env():
    mem = PrioritizedMemory(1, capacity=8, obs_dim=1, n_step=2, gammas=[0.5], num_envs=2, seeds=[3], batch_size=4)
    for t in range(3):  # env 0 rewards 1, env 1 rewards 10: a window never mixes them
        mem.add(np.array([0, 1]), np.full((2, 1), t, np.float32), np.zeros(2, np.int64),
                np.array([1.0, 10.0], np.float32), np.full((2, 1), t + 1, np.float32), np.zeros(2, bool),
                np.zeros(2, bool))
    assert mem.count.tolist() == [4]  # 2 completed windows per env ring
    leaves = mem.sums.leaf(np.zeros(8, int), np.arange(8))
    assert np.flatnonzero(leaves).tolist() == [0, 1, 4, 5]  # ring e's slots at e · 4
    sample = mem.sample(np.arange(20)[:, None])
    rewards = sample.batch["reward"].numpy()
    assert set(np.unique(rewards).tolist()) == {1.5, 15.0}
    assert np.array_equal(rewards == 15.0, sample.indices >= 4)


def test_sampling_depends_on_the_agents_seed_and_counter_only():
    both = _filled(12, agents=2)
    alone = PrioritizedMemory(1, 16, obs_dim=2, seeds=[1], batch_size=8)
    for t in range(12):
        alone.add(np.array([0]), np.full((1, 2), t, np.float32), np.zeros(1, np.int64), np.full(1, t, np.float32),
                  np.full((1, 2), t + 1, np.float32), np.zeros(1, bool), np.zeros(1, bool))
    td = np.linspace(0.0, 2.0, 12, dtype=np.float32)
    both.update(np.arange(12)[None, None].repeat(2, 1), np.stack([td[::-1], td])[None], np.ones((1, 2), bool))
    alone.update(np.arange(12)[None, None], td[None, None], np.ones((1, 1), bool))
    a, b = both.sample(np.array([[5, 9]])), alone.sample(np.array([[9]]))
    assert np.array_equal(a.indices[:, 1], b.indices[:, 0]) and np.array_equal(a.weights[:, 1], b.weights[:, 0])


def test_the_weighted_loss_scales_each_samples_term_and_slope():
    error = torch.tensor([[0.5, -2.0, 3.0]])
    for kind in ("mse", "huber"):
        loss, slope = _loss_and_slope(error, kind)
        same, same_slope = _loss_and_slope(error, kind, torch.ones(1, 3))
        assert torch.equal(loss, same) and torch.equal(slope, same_slope)
        weight = torch.tensor([[1.0, 0.5, 0.0]])
        weighted, weighted_slope = _loss_and_slope(error, kind, weight)
        per = error.square() if kind == "mse" else torch.tensor([[0.125, 1.5, 2.5]])
        assert weighted.item() == pytest.approx(float((weight * per).mean()))
        assert torch.allclose(weighted_slope, weight * slope)


def test_the_replay_keys_are_checked_and_explained():
    with pytest.raises(ConfigError, match="replay='ranked' is invalid"):
        make_config("default", overrides={"replay": "ranked"})
    with pytest.raises(ConfigError, match="priority_alpha"):
        make_config("default", overrides={"replay": "prioritized", "priority_alpha": 1.5})
    unused = {key: why for key, _, _, why in explain(make_config("default"))}
    assert unused["priority_beta"] == "replay is uniform"
    assert unused["replay"] is None
    assert {key: why for key, _, _, why in explain(make_config("default", overrides={"replay": "prioritized"}))
            }["priority_beta"] is None


# ----------------------------------------------------------------------------------------------
# in training
CONFIG = dict(TINY, env_steps=2000, eval_every=500, eval_episodes=2, replay="prioritized", n_step=3)


@pytest.fixture(scope="module")
def population(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("per") / "run"
    lunar_dqn.train(make_config("default", overrides=CONFIG), run, seeds=2, workers=1)
    return run


def _rows(run: Path, name: str, agent: int) -> list[list[str]]:
    import csv

    with (run / name).open() as handle:
        reader = csv.DictReader(handle)
        return [[v for c, v in row.items() if c not in ("wall_s", "eval_s", "agent")]
                for row in reader if int(row["agent"]) == agent]


def test_prioritized_training_learns_from_its_priorities_and_differs_from_uniform(population: Path, tmp_path: Path):
    tensors, state = load_checkpoint(population / rundir.CHECKPOINT)
    tree = tensors["memory_priority"].numpy()
    assert tree.shape[0] == 2 and state["memory"]["max_priority"][0] > 0
    leaves = tree[:, tree.shape[1] // 2:]
    assert len(np.unique(leaves[0][leaves[0] > 0])) > 100  # priorities from TD errors, not all alike
    uniform = tmp_path / "uniform"
    lunar_dqn.train(make_config("default", overrides=dict(CONFIG, replay="uniform")), uniform, seeds=2, workers=1)
    assert _rows(uniform, rundir.EPISODES, 0) != _rows(population, rundir.EPISODES, 0)


def test_a_prioritized_agent_alone_equals_itself_in_the_population(population: Path, tmp_path: Path):
    alone = tmp_path / "alone"
    lunar_dqn.train(make_config("default", overrides=dict(CONFIG, seed=1)), alone, workers=1)
    for name in (rundir.EPISODES, rundir.EVALUATIONS):
        assert _rows(alone, name, 0) == _rows(population, name, 1), name
    assert torch.equal(lunar_dqn.load(alone).theta, lunar_dqn.load(population, agent=1).theta)


def test_a_prioritized_run_cut_mid_episode_resumes_exactly(population: Path, tmp_path: Path):
    cut = tmp_path / "cut"
    result = lunar_dqn.train(make_config("default", overrides=CONFIG), cut, seeds=2, workers=1,
                             on_evaluation=stop_at_evaluation(2))
    assert result.interrupted
    lunar_dqn.resume(cut)
    for k in range(2):
        for name in (rundir.EPISODES, rundir.EVALUATIONS):
            assert _rows(cut, name, k) == _rows(population, name, k), (k, name)
        assert torch.equal(lunar_dqn.load(cut, agent=k).theta, lunar_dqn.load(population, agent=k).theta)
    final = load_checkpoint(cut / rundir.CHECKPOINT)[0]["memory_priority"]
    assert torch.equal(final, load_checkpoint(population / rundir.CHECKPOINT)[0]["memory_priority"])


def test_the_sum_tree_maps_each_prefix_sum_to_the_leaf_whose_half_open_span_holds_it():
    from lunar_dqn.core.prioritized import SumTree

    tree = SumTree(2, 4)
    tree.set(np.array([0, 0, 0, 0, 1, 1, 1, 1]), np.array([0, 1, 2, 3, 0, 1, 2, 3]),
             np.array([1.0, 1.0, 1.0, 1.0, 0.0, 2.0, 0.0, 3.0]))
    np.testing.assert_array_equal(tree.total, [4.0, 5.0])
    # agent 0's spans: [0, 1) [1, 2) [2, 3) [3, 4): a boundary belongs to the leaf that starts there;
    # agent 1's: leaf 0 and 2 are empty, leaf 1 spans [0, 2), leaf 3 [2, 5)
    values = np.array([[0.0, 1.0, 2.0, 3.0, 3.999], [0.0, 1.999, 2.0, 4.0, 4.999]])
    np.testing.assert_array_equal(tree.find(values), [[0, 1, 2, 3, 3], [1, 1, 3, 3, 3]])


def test_a_trees_width_is_the_power_of_two_at_or_above_its_leaves():
    # P ≥ leaves, a power of two; the tree (K, 2P) is what a checkpoint stores
    widths = {leaves: SumTree(3, leaves).tree.shape for leaves in (1, 2, 3, 4, 5, 8, 9)}
    assert widths == {1: (3, 2), 2: (3, 4), 3: (3, 8), 4: (3, 8), 5: (3, 16), 8: (3, 16), 9: (3, 32)}


def test_a_prefix_sum_that_lands_on_a_zero_leaf_moves_to_the_last_positive_leaf_before_it():
    """Leaves 0.5, 0.5, 0.5, 0 (priorities below 1, as p^α often are): a sum at the total (a
    rounding's) descends to leaf 3, whose value is 0, and takes leaf 2; an all-zero tree leaf 0."""
    tree = SumTree(3, 4)
    tree.set(np.zeros(4, int), np.arange(4), np.ones(4))
    tree.set(np.ones(4, int), np.arange(4), np.array([0.5, 0.5, 0.5, 0.0]))  # agent 2: all zeros
    assert tree.find(np.array([[1.0], [1.5], [0.0]])).tolist() == [[1], [2], [0]]


def test_a_memory_without_a_stream_refuses_to_sample():
    mem = PrioritizedMemory(1, 8, obs_dim=2)
    with pytest.raises(ValueError, match="^this memory was built without seeds and batch_size: it has no stream to "
                                         "sample with$"):
        mem.sample(np.array([[0]]))


def test_the_defaults_alpha_and_beta_and_each_agents_env_rings_by_hand():
    """α = 0.6 and β = 0.4 unless given; 2 agents x 2 envs: every sampled row is the transition its
    leaf names in its own agent's env ring (obs = 100 k + 10 e + t), weights (P_i)^-β / max, and
    an agent with nothing stored has weights of 1 without a warning."""
    import warnings

    mem = PrioritizedMemory(3, capacity=8, obs_dim=1, num_envs=2, seeds=[0, 1, 2], batch_size=16)
    slots = np.array([0, 1, 2, 3])  # agents 0 and 1; agent 2 stores nothing
    for t in range(3):
        obs = (100 * (slots // 2) + 10 * (slots % 2) + t).astype(np.float32)[:, None]
        mem.add(slots, obs, np.zeros(4, np.int64), np.zeros(4, np.float32), obs + 1, np.array([0, 0, 0, t == 2]),
                np.zeros(4, bool))
    assert mem.sums.leaf(np.zeros(6, int), np.array([0, 1, 2, 4, 5, 6])).tolist() == [1.0] * 6  # 1 ** α
    mem.update(np.array([[[0, 4], [1, 6], [0, 0]]]), np.array([[[3.0, 0.5], [2.0, 1.0], [0.0, 0.0]]], np.float32),
               np.array([[True, True, False]]))
    p = (np.array([3.0, 0.5, 2.0, 1.0]) + mem.eps) ** 0.6
    assert mem.sums.leaf(np.array([0, 0, 1, 1]), np.array([0, 4, 1, 6])).tolist() == pytest.approx(p.tolist())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sample = mem.sample(np.array([[5, 5, 5]]))
    for k in range(2):
        leaf = sample.indices[0, k]
        env, t = leaf // mem.ring_capacity, leaf % mem.ring_capacity
        np.testing.assert_array_equal(sample.batch["obs"][0, k, :, 0].numpy(), 100 * k + 10 * env + t)
        np.testing.assert_array_equal(sample.batch["done"][0, k].numpy(), (k == 1) & (env == 1) & (t == 2))
        values = mem.sums.leaf(np.full(16, k), leaf)
        w = (values / mem.sums.total[k]) ** -0.4
        np.testing.assert_allclose(sample.weights[0, k], w / w.max(), rtol=1e-6)
    assert sample.weights[0, 2].tolist() == [1.0] * 16
    mem.add(np.array([0]), np.zeros((1, 1), np.float32), np.zeros(1, np.int64), np.zeros(1, np.float32),
            np.ones((1, 1), np.float32), np.zeros(1, bool), np.zeros(1, bool))
    assert mem.sums.leaf(np.array([0]), np.array([3]))[0] == pytest.approx((3.0 + mem.eps) ** 0.6)  # max p ** α


def test_an_episodes_end_enters_each_of_its_open_n_step_windows_at_its_own_slot():
    mem = PrioritizedMemory(1, capacity=8, obs_dim=1, n_step=3, gammas=[0.9], seeds=[0], batch_size=4, alpha=1.0)
    for t, ended in ((0, False), (1, True), (2, False), (3, False), (4, False)):  # episodes of 2 and 3+ steps
        mem.add(np.array([0]), np.full((1, 1), t, np.float32), np.zeros(1, np.int64), np.ones(1, np.float32),
                np.full((1, 1), t + 1, np.float32), np.array([ended]), np.array([ended]))
        if t == 1:  # the end completes both of its windows at once, in slots 0 and 1
            assert np.flatnonzero(mem.sums.leaf(np.zeros(8, int), np.arange(8))).tolist() == [0, 1]
    assert np.flatnonzero(mem.sums.leaf(np.zeros(8, int), np.arange(8))).tolist() == [0, 1, 2]


def test_every_tensor_of_a_sample_is_on_the_memorys_device():
    # the meta device (shapes, no data) stands in for an accelerator on a machine without one
    mem = PrioritizedMemory(1, 8, obs_dim=1, device="meta", seeds=[0], batch_size=2)
    for t in range(3):
        mem.add(np.array([0]), np.full((1, 1), t, np.float32), np.zeros(1, np.int64), np.zeros(1, np.float32),
                np.full((1, 1), t + 1, np.float32), np.zeros(1, bool), np.zeros(1, bool))
    batch = mem.sample(np.array([[0]])).batch
    assert {name: tensor.device.type for name, tensor in batch.items()} == dict.fromkeys(batch, "meta")
    assert set(batch) >= {"obs", "weight"}
