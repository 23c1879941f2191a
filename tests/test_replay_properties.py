"""The replay memory and the sum tree, searched (Hypothesis, derandomized: see conftest, small
sizes): after any sequence of env steps, episode ends and wrap-arounds in any of K agents' E
rings, every sampled n-step transition equals the one computed by hand from the episode it came
from, never crossing an episode or an env; after any updates of a sum tree, its total is the sum
of its leaves and the leaves its prefix sums find are hit as often as their priorities say."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lunar_dqn.core.memory import ReplayMemory
from lunar_dqn.core.prioritized import SumTree

FINAL = 10_000  # an episode's final observation is [ring, FINAL + t]: never the next episode's first


@st.composite
def _plays(draw):
    k, e, n = draw(st.integers(1, 2)), draw(st.integers(1, 3)), draw(st.integers(1, 3))
    capacity = draw(st.integers(e, 4 * e))
    gammas = [0.9, 0.5][:k] if draw(st.booleans()) else [1.0, 0.5][:k]  # the agents' γ differ
    # each step: (ring, reward, how it ends: "" / "terminated" / "truncated")
    ends = st.sampled_from(["", "", "", "", "terminated", "truncated"])
    steps = draw(st.lists(st.tuples(st.integers(0, k * e - 1), st.integers(-3, 9), ends), min_size=4, max_size=50))
    return k, e, n, capacity, gammas, steps


@settings(max_examples=60, deadline=None)
@given(play=_plays())
def test_every_sampled_n_step_transition_equals_the_one_computed_from_its_episode(play):
    k, e, n, capacity, gammas, steps = play
    memory = ReplayMemory(k, capacity=capacity, obs_dim=2, n_step=n, gammas=gammas, num_envs=e,
                          seeds=list(range(k)), batch_size=16)
    log: list[list[tuple[float, bool, bool, float]]] = [[] for _ in range(k * e)]  # per ring: reward, done, ended, next
    for ring, reward, end in steps:
        t = len(log[ring])
        ended, done = end != "", end == "terminated"
        following = FINAL + t if ended else t + 1
        memory.add(np.array([ring]), np.array([[ring, t]], np.float32), np.array([t % 4]),
                   np.array([reward], np.float32), np.array([[ring, following]], np.float32), np.array([done]),
                   np.array([ended]))
        log[ring].append((float(reward), done, ended, float(following)))

    def window(ring: int, t: int) -> int | None:
        """The horizon of the window from step t of ``ring``, None while it is incomplete."""
        for i in range(n):
            if t + i >= len(log[ring]):
                return None
            if log[ring][t + i][2]:
                return i + 1
        return n

    held = []
    for ring in range(k * e):
        complete = [t for t in range(len(log[ring])) if window(ring, t) is not None]
        held.append(set(complete[-memory.ring_capacity:]))
    assert memory.count.tolist() == [sum(len(held[a * e + j]) for j in range(e)) for a in range(k)]
    sample = memory.sample(np.arange(3)[:, None] + np.zeros(k, np.int64))
    batch = {name: value.numpy() for name, value in sample.batch.items()}
    for agent in range(k):
        if memory.count[agent] == 0:
            continue  # an agent learns only once its memory holds a batch
        for g in range(3):
            for b in range(16):
                ring, t = (int(v) for v in batch["obs"][g, agent, b])
                assert ring // e == agent, "an agent samples only its own rings"
                assert t in held[ring], (ring, t, held[ring])
                m = window(ring, t)
                steps_ = log[ring][t:t + m]
                assert batch["reward"][g, agent, b] == pytest.approx(
                    sum(gammas[agent] ** i * s[0] for i, s in enumerate(steps_)), rel=1e-6)
                assert batch["done"][g, agent, b] == float(steps_[-1][1])
                assert batch["next_obs"][g, agent, b].tolist() == [ring, steps_[-1][3]]  # same env, same episode
                assert batch["action"][g, agent, b] == t % 4
                if n > 1:
                    assert batch["horizon"][g, agent, b] == m


@settings(max_examples=60, deadline=None)
@given(k=st.integers(1, 3), leaves=st.integers(1, 20), data=st.data())
def test_a_sum_trees_total_is_its_sum_and_prefix_sums_find_leaves_as_often_as_their_values(k, leaves, data):
    tree = SumTree(k, leaves)
    want = np.zeros((k, leaves))
    for _ in range(data.draw(st.integers(1, 6), label="updates")):
        size = data.draw(st.integers(1, 24), label="size")  # a few leaves walk up one by one, many level by level
        agents = np.array(data.draw(st.lists(st.integers(0, k - 1), min_size=size, max_size=size)))
        at = np.array(data.draw(st.lists(st.integers(0, leaves - 1), min_size=size, max_size=size)))
        values = np.array(data.draw(st.lists(st.sampled_from([0.0, 0.25, 1.0, 3.0, 7.5]), min_size=size,
                                             max_size=size)))
        tree.set(agents, at, values)
        for a, j, v in zip(agents, at, values, strict=True):  # a leaf given twice: the later value
            want[a, j] = v
    np.testing.assert_allclose(tree.total, want.sum(axis=1), rtol=1e-12)
    np.testing.assert_array_equal(tree.leaf(np.arange(k)[:, None], np.arange(leaves)[None]), want)
    points = 4000  # evenly spaced prefix sums: a leaf's share of them is its share of the total, ±1
    found = tree.find((np.arange(points) + 0.5)[None, :] / points * tree.total[:, None])
    for a in range(k):
        if want[a].sum() == 0:
            continue
        counts = np.bincount(found[a], minlength=leaves)[:leaves]
        assert np.all(np.abs(counts - points * want[a] / want[a].sum()) <= 1), (want[a], counts)
        assert np.all(counts[want[a] == 0] == 0)  # a leaf of priority 0 is never sampled
