"""The batched MLP against K nn.Sequential nets; the replay ring buffer."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lunar_dqn.core.memory import ReplayMemory
from lunar_dqn.core.networks import Layout


def test_batched_network_equals_k_separate_sequential_mlps():
    torch.manual_seed(0)
    sizes = (8, 32, 16, 4)
    nets = [torch.nn.Sequential(torch.nn.Linear(8, 32), torch.nn.ReLU(), torch.nn.Linear(32, 16), torch.nn.ReLU(),
                                torch.nn.Linear(16, 4)) for _ in range(3)]
    layout = Layout(sizes)
    theta = torch.stack([layout.from_linear([m.weight for m in n if isinstance(m, torch.nn.Linear)],
                                            [m.bias for m in n if isinstance(m, torch.nn.Linear)]) for n in nets])
    x = torch.randn(3, 5, 8)
    out = layout.forward(layout.unpack(theta), x)
    for k, net in enumerate(nets):
        torch.testing.assert_close(out[k], net(x[k]), rtol=1e-5, atol=1e-6)


def test_init_matches_nn_linear_ranges_and_depends_on_the_seed_only():
    layout = Layout((8, 64, 4))
    a = layout.init([3, 4])
    b = layout.init([4])
    torch.testing.assert_close(a[1], b[0], rtol=0, atol=0)
    (w1, b1), (w2, _) = layout.unpack(a)
    assert w1.abs().max() <= 1 / np.sqrt(8) and w2.abs().max() <= 1 / np.sqrt(64)
    assert w1.abs().max() > 0.9 / np.sqrt(8)


def test_the_dueling_head_is_the_value_plus_the_centred_advantage():
    torch.manual_seed(1)
    plain, dueling = Layout((8, 32, 5)), Layout((8, 32, 4), dueling=True)  # the same parameters: V and A's 4
    assert plain.size == dueling.size
    theta = torch.randn(2, plain.size)
    x = torch.randn(2, 6, 8)
    raw = plain.forward(plain.unpack(theta), x)                  # (K, B, 1 + A): V, then A
    q = dueling.forward(dueling.unpack(theta), x)                # (K, B, A)
    value, advantage = raw[..., :1], raw[..., 1:]
    torch.testing.assert_close(q, value + advantage - advantage.mean(dim=-1, keepdim=True))
    torch.testing.assert_close(q.mean(dim=-1), value[..., 0])   # identifiable: the mean Q is V


def test_layer_norm_layers_equal_torchs_layer_norm_with_their_gain_and_shift():
    torch.manual_seed(2)
    layout = Layout((8, 32, 16, 4), layer_norm=True)
    theta = torch.randn(3, layout.size)  # random gains and shifts too, not their initial 1 and 0
    x = torch.randn(3, 5, 8)
    layers = layout.unpack(theta)
    expected = x
    for i, layer in enumerate(layers):
        expected = torch.baddbmm(layer[1], expected, layer[0])
        if i < len(layers) - 1:
            width = expected.shape[-1]
            expected = torch.relu(torch.nn.functional.layer_norm(expected, (width,), eps=1e-5) * layer[2] + layer[3])
    torch.testing.assert_close(layout.forward(layers, x), expected, rtol=1e-5, atol=1e-5)


def _add(mem: ReplayMemory, agents: np.ndarray, value: float) -> None:
    """One step per agent in ``agents``: obs = reward = value, next obs value + 1, no episode end."""
    j = len(agents)
    mem.add(agents, np.full((j, 2), value, np.float32), np.full(j, int(value) % 4), np.full(j, value, np.float32),
            np.full((j, 2), value + 1, np.float32), np.zeros(j, np.float32), np.zeros(j, bool))


def test_ring_buffer_wraps_around_per_agent():
    mem = ReplayMemory(2, capacity=3, obs_dim=2)
    for v in range(5):
        _add(mem, np.array([0, 1]) if v < 2 else np.array([0]), float(v))
    assert mem.count.tolist() == [3, 2] and mem.steps.tolist() == [5, 2]
    batch = mem.gather(np.array([[0, 1, 2], [0, 1, 0]]))
    assert batch["reward"][0].tolist() == [3.0, 4.0, 2.0]   # slot u: the newest step ≡ u (mod 3)
    assert batch["reward"][1].tolist() == [0.0, 1.0, 0.0]   # agent 1 untouched by agent 0's writes
    assert batch["next_obs"][0, 1].tolist() == [5.0, 5.0]
    assert mem.obs.shape == (2, 4, 2)  # capacity + n_step rows: each observation stored once


def test_sampling_is_uniform_over_filled_slots_and_per_agent():
    mem = ReplayMemory(2, capacity=10, obs_dim=2, seeds=[1, 2], batch_size=8)
    for v in range(10):
        _add(mem, np.array([0]) if v >= 4 else np.array([0, 1]), float(v))
    sample = mem.sample(np.arange(2000)[:, None].repeat(2, axis=1))  # 2000 batches of 8 per agent
    rewards = sample.batch["reward"].numpy()                         # (2000, 2, 8): reward = the step stored
    counts = [np.bincount(rewards[:, k].astype(int).ravel(), minlength=10) for k in range(2)]
    assert counts[1][4:].sum() == 0                      # agent 1 holds 4 transitions only
    assert np.all(np.abs(counts[0] - 1600) < 200)
    assert np.all(np.abs(counts[1][:4] - 4000) < 300)
    assert sample.batch["obs"].shape == (2000, 2, 8, 2) and sample.batch["action"].shape == (2000, 2, 8)
    assert np.array_equal(sample.batch["obs"][..., 0].numpy(), rewards)  # each field from the same step
    assert np.array_equal(sample.batch["next_obs"][..., 0].numpy(), rewards + 1)
    assert np.all(sample.weights == 1.0) and sample.indices.shape == (2000, 2, 8)


def test_sample_depends_on_the_agents_seed_and_counter_only():
    mem = ReplayMemory(3, capacity=50, obs_dim=2, seeds=[5, 6, 7], batch_size=16)
    alone = ReplayMemory(1, capacity=50, obs_dim=2, seeds=[6], batch_size=16)
    for v in range(50):
        _add(mem, np.arange(3), float(v))
        _add(alone, np.arange(1), float(v))
    a = mem.sample(np.array([[9, 3, 9]])).batch
    b = alone.sample(np.array([[3]])).batch
    for name in a:
        assert torch.equal(a[name][0, 1], b[name][0, 0]), name
    assert not torch.equal(a["reward"][0, 0], a["reward"][0, 2])  # seeds 5 and 7 draw other batches
    again = mem.sample(np.array([[9, 4, 9]])).batch
    assert not torch.equal(a["reward"][0, 1], again["reward"][0, 1])  # another counter, another batch


def test_no_replay_memory_trains_on_exactly_the_last_transitions():
    mem = ReplayMemory(1, capacity=4, obs_dim=2, seeds=[0], batch_size=4)
    for v in range(6):
        _add(mem, np.array([0]), float(v))
    for counter in range(3):  # every batch: the last 4 transitions, each once
        assert sorted(mem.sample(np.array([[counter]])).batch["reward"][0, 0].tolist()) == [2.0, 3.0, 4.0, 5.0]


def test_training_steps_the_base_env_with_the_same_episodes_as_gymnasium_make():
    """TrainEnvs skips gymnasium.make's wrappers and applies the time limit itself: rewards,
    observations, lengths and truncations are those of the wrapped env."""
    import gymnasium as gym

    from lunar_dqn.core.envs import TrainEnvs, base_and_limit, make_env, train_episode_seed

    envs = TrainEnvs("LunarLander-v3", {"max_episode_steps": 80}, [3])
    assert envs.limit == 80 and not isinstance(envs.envs[0], gym.Wrapper)
    wrapped = make_env("LunarLander-v3", {"max_episode_steps": 80})
    ends = {"terminated": 0, "truncated": 0}
    episode = 0
    envs.start(0, episode)
    obs, _ = wrapped.reset(seed=train_episode_seed(3, episode))
    for action in np.random.default_rng(0).integers(0, 4, 1500):
        assert np.array_equal(obs, envs.obs[0])
        obs, reward, terminated, truncated, _ = wrapped.step(int(action))
        _, ours, our_terminated, our_truncated = envs.step(np.array([0]), np.array([action]))
        assert (ours[0], our_terminated[0], our_truncated[0]) == (np.float32(reward), terminated, truncated)
        if terminated or truncated:
            ends["terminated" if terminated else "truncated"] += 1
            episode += 1
            envs.start(0, episode)
            obs, _ = wrapped.reset(seed=train_episode_seed(3, episode))
    assert ends["truncated"] >= 2 and ends["terminated"] >= 1
    assert base_and_limit(gym.wrappers.RecordEpisodeStatistics(wrapped))[1] is None  # other wrappers: as made


def test_a_warm_up_batch_has_the_shapes_dtypes_and_device_of_a_sample():
    """Built before anything is stored (the compiled step's first call): every array a sample has,
    shaped (G, K, B, ...); a weighted memory's weights are ones."""
    from lunar_dqn.core.prioritized import PrioritizedMemory

    for memory in (ReplayMemory, PrioritizedMemory):
        mem = memory(2, 16, obs_dim=2, seeds=[0, 1], batch_size=4, device="meta")
        warm = mem.warm_up_sample(5)
        for k in range(2):
            _add(mem, np.array([k]), float(k))
        real = mem.sample(np.zeros((5, 2), np.int64)).batch
        assert {n: (t.shape, t.dtype, t.device.type) for n, t in warm.items()} == \
            {n: (t.shape, t.dtype, "meta") for n, t in real.items()}, memory
        assert warm["obs"].shape == (5, 2, 4, 2) and ("weight" in warm) == mem.weighted
    weights = PrioritizedMemory(2, 16, obs_dim=3, seeds=[0, 1], batch_size=4).warm_up_sample(1)["weight"]
    assert torch.equal(weights, torch.ones(1, 2, 4))


def test_no_replay_takes_each_held_transition_once_only_for_an_agent_whose_memory_is_full():
    mem = ReplayMemory(2, 4, obs_dim=2, seeds=[0, 1], batch_size=4)
    for t in range(5):
        _add(mem, np.array([0]), float(t))  # agent 0: full (4 of 4)
    for t in range(2):
        _add(mem, np.array([1]), float(t))  # agent 1: 2 of 4, sampled with replacement from its 2
    idx = mem.sample(np.arange(6).reshape(3, 2)).indices
    assert (np.sort(idx[:, 0], axis=-1) == np.arange(4)).all()
    assert set(idx[:, 1].ravel().tolist()) <= {0, 1} and (np.sort(idx[:, 1], axis=-1) != np.arange(4)).any()


def test_a_memory_without_a_stream_refuses_to_sample():
    with pytest.raises(ValueError, match="^this memory was built without seeds and batch_size: it has no stream to "
                                         "sample with$"):
        ReplayMemory(1, 8, obs_dim=2).sample(np.array([[0]]))
    for half in ({"seeds": [0]}, {"batch_size": 4}):  # both are needed
        with pytest.raises(ValueError, match="no stream to sample with"):
            ReplayMemory(1, 8, obs_dim=2, **half).sample(np.array([[0]]))


def test_n_step_returns_without_gammas_are_plain_sums():
    mem = ReplayMemory(1, 8, obs_dim=2, n_step=3)  # γ = 1 for every agent
    for t in range(4):
        _add(mem, np.array([0]), float(t + 1))
    assert mem.gather(np.array([[0, 1]]))["reward"].tolist() == [[1.0 + 2.0 + 3.0, 2.0 + 3.0 + 4.0]]


def test_a_memorys_checkpoint_keeps_each_array_in_its_own_dtype():
    # (K·E, rows) per array, rows = capacity + n_step (here 9); the side ring 16 slots to start
    tensors, _ = ReplayMemory(1, 8, obs_dim=2).state()
    assert {name: (str(t.dtype).removeprefix("torch."), tuple(t.shape)) for name, t in tensors.items()} == {
        "obs": ("float32", (1, 9, 2)), "action": ("int64", (1, 9)), "reward": ("float32", (1, 9)),
        "done": ("bool", (1, 9)), "ended": ("bool", (1, 9)), "end_slot": ("int32", (1, 9)),
        "final_obs": ("float32", (1, 16, 2)), "final_step": ("int64", (1, 16))}


def test_init_draws_weights_and_biases_as_nn_linear_does_and_layer_norm_starts_at_identity():
    """Each layer's weight and bias: U(-1/sqrt(fan_in), 1/sqrt(fan_in)), both signs near both ends
    (nn.Linear's default); LayerNorm's gains 1 and shifts 0 (nn.LayerNorm's)."""
    import math

    layout = Layout((8, 32, 16, 4), layer_norm=True)
    layers = layout.unpack(layout.init([0, 1]))
    for i, layer in enumerate(layers):
        weight, bias = layer[0], layer[1]
        bound = 1.0 / math.sqrt(weight.shape[1])
        for values in (weight, bias):
            assert values.abs().max() <= bound
            if values.shape[-1] >= 16:  # enough draws that both ends are reached
                assert values.min() < -bound / 2 and values.max() > bound / 2, i
        if i < len(layers) - 1:
            gain, shift = layer[2], layer[3]
            assert torch.equal(gain, torch.ones_like(gain)) and torch.equal(shift, torch.zeros_like(shift))
