"""TD targets, losses, per-agent Adam and clipping, target syncs and divergence."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lunar_dqn.config import Config
from lunar_dqn.core.learner import Learner, done_flags, td_loss, td_targets
from lunar_dqn.core.networks import Layout
from lunar_dqn.training.population import learner_spec

T = torch.tensor


def test_done_flags_terminal_vs_truncated_under_both_modes():
    terminated = np.array([True, False, False, True])
    truncated = np.array([False, True, False, True])
    np.testing.assert_array_equal(done_flags(terminated, truncated, "bootstrap"), [1, 0, 0, 1])
    np.testing.assert_array_equal(done_flags(terminated, truncated, "terminal"), [1, 1, 0, 1])


def test_td_targets_by_hand():
    # one agent, two transitions; Q(s', .) from the target net and from the online net
    reward = T([[1.0, -2.0]])
    done = T([[0.0, 1.0]])
    gamma = T([[0.9]])
    q_target = T([[[1.0, 5.0, 3.0], [7.0, 0.0, 0.0]]])
    q_online = T([[[0.0, 1.0, 9.0], [0.0, 0.0, 0.0]]])
    # vanilla: max over the target net: 1 + 0.9 * 5; terminal: just r
    torch.testing.assert_close(td_targets(reward, done, gamma, q_target), T([[1.0 + 0.9 * 5.0, -2.0]]))
    # double: a' = argmax online = 2, valued by target = 3
    torch.testing.assert_close(td_targets(reward, done, gamma, q_target, q_online), T([[1.0 + 0.9 * 3.0, -2.0]]))
    # no target network: the online values stand in for the target's: max = 9
    torch.testing.assert_close(td_targets(reward, done, gamma, q_online), T([[1.0 + 0.9 * 9.0, -2.0]]))
    # truncated under "bootstrap": done = 0, so it bootstraps; under "terminal": done = 1
    trunc = done_flags(np.array([False]), np.array([True]), "bootstrap")
    y = td_targets(T([[1.0]]), T([list(trunc)]), gamma, T([[[2.0, 4.0]]]))
    torch.testing.assert_close(y, T([[1.0 + 0.9 * 4.0]]))
    trunc = done_flags(np.array([False]), np.array([True]), "terminal")
    torch.testing.assert_close(td_targets(T([[1.0]]), T([list(trunc)]), gamma, T([[[2.0, 4.0]]])), T([[1.0]]))


def test_losses_by_hand():
    pred, target = T([[0.0, 0.0, 0.0]]), T([[0.5, 2.0, -3.0]])
    torch.testing.assert_close(td_loss(pred, target, "mse"), T([(0.25 + 4 + 9) / 3]))
    torch.testing.assert_close(td_loss(pred, target, "huber"), T([(0.125 + 1.5 + 2.5) / 3]))


def _batch(k: int, b: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {"obs": torch.randn(k, b, 8, generator=g), "next_obs": torch.randn(k, b, 8, generator=g),
            "action": torch.randint(0, 4, (k, b), generator=g), "reward": torch.randn(k, b, generator=g),
            "done": (torch.rand(k, b, generator=g) < 0.2).float()}


def _reference_step(layout, row, target_row, batch, k, config, opt_state):
    """One agent with nn.Linear layers and torch.optim.Adam, the textbook way."""
    net, opt = opt_state
    obs, nxt = batch["obs"][k], batch["next_obs"][k]
    q = net(obs).gather(1, batch["action"][k].unsqueeze(1)).squeeze(1)
    with torch.no_grad():
        nq = net(nxt).max(1).values if config.target_update == 0 else target_row(nxt).max(1).values
        y = batch["reward"][k] + config.gamma * (1 - batch["done"][k]) * nq
    loss = torch.nn.functional.mse_loss(q, y)
    opt.zero_grad()
    loss.backward()
    if config.max_grad_norm > 0:
        torch.nn.utils.clip_grad_norm_(net.parameters(), config.max_grad_norm)
    opt.step()
    return loss.item()


def _sequential(layout: Layout, row: torch.Tensor) -> torch.nn.Sequential:
    mods: list[torch.nn.Module] = []
    for i, (w, b) in enumerate(layout.unpack(row.unsqueeze(0))):
        lin = torch.nn.Linear(w.shape[1], w.shape[2])
        with torch.no_grad():
            lin.weight.copy_(w[0].t())
            lin.bias.copy_(b[0, 0])
        mods.append(lin)
        if i < len(layout.sizes) - 2:
            mods.append(torch.nn.ReLU())
    return torch.nn.Sequential(*mods)


def test_per_agent_learning_rates_equal_one_adam_per_agent():
    base = Config(hidden_sizes=(16, 8), loss="mse", double_dqn=False, target_update=0, max_grad_norm=0.5,
                  adam_betas=(0.9, 0.98), batch_size=16, learning_starts=16)
    configs = [base.replace(seed=0, learning_rate=1e-3), base.replace(seed=1, learning_rate=3e-2, gamma=0.5),
               base.replace(seed=2, learning_rate=1e-4, adam_betas=[0.5, 0.9], max_grad_norm=0)]
    layout = Layout((8, 16, 8, 4))
    learner = Learner(layout, learner_spec(configs))
    refs = []
    for k, c in enumerate(configs):
        net = _sequential(layout, learner.theta[k].detach().clone())
        refs.append((net, torch.optim.Adam(net.parameters(), lr=c.learning_rate, betas=c.adam_betas,
                                           eps=c.adam_eps)))
    for step in range(20):
        batch = _batch(3, 16, seed=step)
        losses = learner.step(batch, np.ones(3, bool))
        for k, c in enumerate(configs):
            ref_loss = _reference_step(layout, None, None, batch, k, c, refs[k])
            assert losses[k] == pytest.approx(ref_loss, rel=1e-4, abs=1e-6)
    for k in range(3):
        mine = _sequential(layout, learner.theta[k].detach())
        for p, q in zip(mine.parameters(), refs[k][0].parameters(), strict=True):
            torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-5)


def test_masked_agents_do_not_move_and_diverged_agents_stay_out():
    configs = [Config(seed=s, hidden_sizes=(8,), batch_size=4, learning_starts=4) for s in range(3)]
    learner = Learner(Layout((8, 8, 4)), learner_spec(configs))
    before = learner.theta.detach().clone()
    batch = _batch(3, 4)
    batch["reward"][2, 0] = float("nan")  # agent 2's loss is NaN
    losses = learner.step(batch, np.array([True, False, True]))
    assert np.isfinite(losses[0]) and np.isnan(losses[1]) and np.isnan(losses[2])
    assert learner.diverged.tolist() == [False, False, True]
    assert not torch.equal(learner.theta[0], before[0])
    torch.testing.assert_close(learner.theta[1:], before[1:], rtol=0, atol=0)
    # a diverged agent stays out even when asked in; agent 0's result does not depend on it
    again = learner.step(_batch(3, 4, seed=1), np.ones(3, bool))
    assert np.isnan(again[2]) and learner.steps.tolist() == [2, 1, 0]


def test_target_sync_hard_and_polyak_per_agent():
    configs = [Config(seed=0, target_update=10, target_tau=1.0), Config(seed=1, target_update=5, target_tau=0.5)]
    learner = Learner(Layout((8, 4, 4)), learner_spec(configs))
    with torch.no_grad():
        learner.theta.add_(1.0)
    old_target = learner.target.clone()
    due = learner.due_for_sync(np.array([10, 10]))
    assert due.tolist() == [True, True]
    assert learner.due_for_sync(np.array([5, 5])).tolist() == [False, True]
    learner.sync_target(due)
    torch.testing.assert_close(learner.target[0], learner.theta[0])
    torch.testing.assert_close(learner.target[1], 0.5 * (old_target[1] + learner.theta[1]))


def test_double_dqn_changes_the_update():
    a = Config(seed=0, hidden_sizes=(8,), batch_size=4, learning_starts=4, double_dqn=True, target_update=100)
    layout = Layout((8, 8, 4))
    la, lb = Learner(layout, learner_spec([a])), Learner(layout, learner_spec([a.replace(double_dqn=False)]))
    with torch.no_grad():  # make online and target differ so that double DQN matters
        la.target.mul_(-1.0)
        lb.target.mul_(-1.0)
    batch = _batch(1, 4)
    # by hand from the two networks' Q-values: double DQN values the online net's argmax a' by the
    # target net, vanilla takes the target net's max; the Huber loss of each against Q(s, a)
    layout = Layout((8, 8, 4))
    with torch.no_grad():
        q = layout.forward(layout.unpack(la.theta), batch["obs"])[0].gather(1, batch["action"][0][:, None])[:, 0]
        online = layout.forward(layout.unpack(la.theta), batch["next_obs"])[0]
        target = layout.forward(layout.unpack(la.target), batch["next_obs"])[0]
    double = target.gather(1, online.argmax(1, keepdim=True))[:, 0]
    vanilla = target.max(1).values
    assert not torch.allclose(double, vanilla)  # the batch is one where the two rules disagree
    expected = []
    for value in (double, vanilla):
        y = batch["reward"][0] + a.gamma * (1 - batch["done"][0]) * value
        expected.append(torch.nn.functional.smooth_l1_loss(q, y).item())
    assert la.step(batch, np.ones(1, bool))[0] == pytest.approx(expected[0], rel=1e-5)
    assert lb.step(batch, np.ones(1, bool))[0] == pytest.approx(expected[1], rel=1e-5)
    assert expected[0] != pytest.approx(expected[1], rel=1e-3)


def test_double_dqn_without_a_target_network_is_vanilla_dqn_exactly():
    # a' = argmax of θ's Q(s′), valued by θ: max Q(s′) of θ, so the same floats as vanilla DQN,
    # although the stale target row (never synced under target_update 0) differs from θ
    a = Config(seed=0, hidden_sizes=(8,), batch_size=4, learning_starts=4, double_dqn=True, target_update=0)
    layout = Layout((8, 8, 4))
    la, lb = Learner(layout, learner_spec([a])), Learner(layout, learner_spec([a.replace(double_dqn=False)]))
    with torch.no_grad():
        la.target.mul_(-1.0)
        lb.target.mul_(-1.0)
    for seed in range(5):
        batch = _batch(1, 4, seed=seed)
        assert la.step(batch, np.ones(1, bool))[0] == lb.step(batch, np.ones(1, bool))[0]
    assert torch.equal(la.theta, lb.theta) and not torch.equal(la.theta, Learner(layout, learner_spec([a])).theta)


def test_polyak_sync_with_tau_0_1_by_hand():
    # target <- 0.1 * theta + 0.9 * target, for the agent in the mask only
    configs = [Config(seed=0, target_update=5, target_tau=0.1), Config(seed=1, target_update=5, target_tau=0.1)]
    learner = Learner(Layout((8, 4, 4)), learner_spec(configs))
    with torch.no_grad():
        learner.theta.fill_(2.0)
        learner.target.fill_(1.0)
    learner.sync_target(np.array([True, False]))
    torch.testing.assert_close(learner.target[0], torch.full_like(learner.target[0], 1.1))  # 0.1 * 2 + 0.9 * 1
    assert torch.all(learner.target[1] == 1.0)
    learner.sync_target(np.array([True, False]))
    torch.testing.assert_close(learner.target[0], torch.full_like(learner.target[0], 1.19))  # 0.2 + 0.9 * 1.1
    assert torch.all(learner.target[1] == 1.0)


def _linear_learner(double: bool) -> Learner:
    """One agent, a linear Q-network (8 -> 4) whose Q-values are its biases when obs = 0: online
    Q = (1, 2, 3, 4), target Q = (10, 20, 30, 5); Huber loss, no clipping, lr 0.01."""
    config = Config(seed=0, hidden_sizes=(4,), batch_size=2, learning_starts=2, double_dqn=double,
                    target_update=100, loss="huber", max_grad_norm=0.0, learning_rate=0.01, gamma=0.5)
    layout = Layout((8, 4))
    learner = Learner(layout, learner_spec([config]))
    with torch.no_grad():
        learner.theta.zero_()
        learner.target.zero_()
        learner.theta[0, -4:] = torch.tensor([1.0, 2.0, 3.0, 4.0])
        learner.target[0, -4:] = torch.tensor([10.0, 20.0, 30.0, 5.0])
    return learner


@pytest.mark.parametrize("double", [True, False])
def test_double_and_vanilla_dqn_step_by_hand(double: bool):
    learner = _linear_learner(double)
    batch = {"obs": torch.zeros(1, 2, 8), "next_obs": torch.zeros(1, 2, 8), "action": T([[0, 2]]),
             "reward": T([[1.0, -1.0]]), "done": T([[0.0, 0.0]])}
    # V(s'): double DQN takes a' = argmax online = 3 and values it by the target: 5; vanilla: max target = 30
    value = 5.0 if double else 30.0
    y = np.array([1.0 + 0.5 * value, -1.0 + 0.5 * value])
    error = np.array([1.0, 3.0]) - y  # Q(s, a) = online biases of actions 0 and 2
    huber = np.where(np.abs(error) < 1, 0.5 * error**2, np.abs(error) - 0.5)
    loss = learner.step(batch, np.ones(1, bool))
    assert loss[0] == pytest.approx(huber.mean(), rel=1e-6)
    # obs = 0: only the biases of actions 0 and 2 get gradients; Adam's first step moves each by
    # lr * sign(gradient) (m / sqrt(v) = g / |g|), and the rest not at all
    grad = np.zeros(4)
    for a, e in zip([0, 2], error, strict=True):
        grad[a] += np.clip(e, -1, 1) / 2
    expected = np.array([1.0, 2.0, 3.0, 4.0]) - 0.01 * np.sign(grad)
    np.testing.assert_allclose(learner.theta[0, -4:].detach().numpy(), expected, rtol=1e-6)
    assert torch.all(learner.theta[0, :-4] == 0)
    assert torch.all(learner.target[0, -4:] == T([10.0, 20.0, 30.0, 5.0]))  # a step never moves the target


def _reference_default_step(net, target, opt, batch, k, config) -> tuple[float, float]:
    """The default preset's step for one agent, the textbook way: double DQN on a target network,
    smooth L1 (Huber, beta 1), clip_grad_norm_, torch.optim.Adam. Returns (loss, gradient norm)."""
    obs, nxt = batch["obs"][k], batch["next_obs"][k]
    q = net(obs).gather(1, batch["action"][k].unsqueeze(1)).squeeze(1)
    with torch.no_grad():
        best = net(nxt).argmax(1, keepdim=True)
        value = target(nxt).gather(1, best).squeeze(1)
        y = batch["reward"][k] + config.gamma * (1 - batch["done"][k]) * value
    loss = torch.nn.functional.smooth_l1_loss(q, y)
    opt.zero_grad()
    loss.backward()
    norm = torch.nn.utils.clip_grad_norm_(net.parameters(), config.max_grad_norm)
    opt.step()
    return loss.item(), norm.item()


def test_the_default_presets_whole_step_equals_a_reference_built_from_torch_nn():
    from lunar_dqn.config import make_config

    base = make_config("default", overrides={"hidden_sizes": [32, 16], "batch_size": 16})
    assert base.loss == "huber" and base.double_dqn and base.target_update > 0 and base.max_grad_norm == 10
    configs = [base.replace(seed=0), base.replace(seed=1, learning_rate=3e-3)]
    layout = Layout((8, 32, 16, 4))
    learner = Learner(layout, learner_spec(configs))
    refs = []
    for k, c in enumerate(configs):
        net = _sequential(layout, learner.theta[k].detach().clone())
        target = _sequential(layout, learner.target[k].detach().clone())
        refs.append((net, target, torch.optim.Adam(net.parameters(), lr=c.learning_rate, betas=c.adam_betas,
                                                   eps=c.adam_eps)))
    norms = []
    for step in range(1, 31):
        batch = _batch(2, 16, seed=step)
        if step % 2:  # large inputs on odd steps: gradient norms above 10, so the clip acts
            batch["obs"], batch["next_obs"] = batch["obs"] * 100, batch["next_obs"] * 100
        losses = learner.step(batch, np.ones(2, bool))
        for k, c in enumerate(configs):
            net, target, opt = refs[k]
            ref_loss, norm = _reference_default_step(net, target, opt, batch, k, c)
            norms.append(norm)
            assert losses[k] == pytest.approx(ref_loss, rel=1e-4, abs=1e-6)
        if step % 10 == 0:  # a hard target sync, as train does every target_update env steps
            learner.sync_target(np.ones(2, bool))
            for net, target, _ in refs:
                target.load_state_dict(net.state_dict())
    assert max(norms) > 10 and min(norms) < 10  # both sides of the clip were exercised
    for k in range(2):
        for p, q in zip(_sequential(layout, learner.theta[k].detach()).parameters(), refs[k][0].parameters(),
                        strict=True):
            torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-5)
        for p, q in zip(_sequential(layout, learner.target[k].detach()).parameters(), refs[k][1].parameters(),
                        strict=True):
            torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-5)


def test_a_non_finite_gradient_with_a_finite_loss_marks_only_that_agent_diverged():
    # MSE with a TD error of 1.5e19: the loss (2.25e38) is a finite float32, but the last layer's
    # gradient, hidden activation (~1e20) x 2 x error, overflows to inf
    config = Config(seed=0, hidden_sizes=(8,), batch_size=1, learning_starts=1, loss="mse", max_grad_norm=0.0,
                    target_update=0, double_dqn=False, divergence_loss=1e39)
    learner = Learner(Layout((8, 8, 4)), learner_spec([config, config.replace(seed=1)]))
    obs = torch.full((2, 1, 8), 1e20)
    obs[1] = 0.5  # agent 1: an ordinary batch
    q = learner.q_values(obs)[:, 0, 0]  # action 0 taken; done = 1, so the target is the reward
    reward = torch.stack([q[0] - 1.5e19, q[1] + 1.0]).view(2, 1)
    error = (q - reward[:, 0]).double()
    assert torch.isfinite(q).all() and torch.isfinite((q - reward[:, 0]).square()).all()  # a finite loss
    assert abs(error[0].item()) == pytest.approx(1.5e19, rel=1e-3)
    before = learner.theta.detach().clone()
    batch = {"obs": obs, "next_obs": obs, "action": torch.zeros(2, 1, dtype=torch.long), "reward": reward,
             "done": torch.ones(2, 1)}
    losses = learner.step(batch, np.ones(2, bool))
    assert learner.diverged.tolist() == [True, False]
    assert np.isnan(losses[0]) and losses[1] == pytest.approx(1.0, rel=1e-5)
    assert torch.equal(learner.theta[0], before[0]) and not torch.equal(learner.theta[1], before[1])
    assert learner.steps.tolist() == [0, 1]


def test_a_finite_loss_above_divergence_loss_marks_only_that_agent_diverged():
    # MSE with a TD error of 1e3 for agent 0: loss 1e6, finite but past its divergence_loss of 1e4
    # (agent 1's error of 1 stays below): agent 0 is marked and not stepped, agent 1 steps
    config = Config(seed=0, hidden_sizes=(8,), batch_size=1, learning_starts=1, loss="mse", max_grad_norm=0.0,
                    target_update=0, double_dqn=False, divergence_loss=1e4)
    learner = Learner(Layout((8, 8, 4)), learner_spec([config, config.replace(seed=1)]))
    obs = torch.full((2, 1, 8), 0.5)
    q = learner.q_values(obs)[:, 0, 0]  # action 0 taken; done = 1, so the target is the reward
    reward = torch.stack([q[0] - 1e3, q[1] + 1.0]).view(2, 1)
    before = learner.theta.detach().clone()
    batch = {"obs": obs, "next_obs": obs, "action": torch.zeros(2, 1, dtype=torch.long), "reward": reward,
             "done": torch.ones(2, 1)}
    losses = learner.step(batch, np.ones(2, bool))
    assert learner.diverged.tolist() == [True, False]
    assert np.isnan(losses[0]) and losses[1] == pytest.approx(1.0, rel=1e-4)
    assert torch.equal(learner.theta[0], before[0]) and not torch.equal(learner.theta[1], before[1])
    assert learner.steps.tolist() == [0, 1]


def test_a_checkpoint_without_beta_powers_gets_them_from_the_step_count():
    configs = [Config(seed=0, hidden_sizes=(8,), batch_size=4, learning_starts=4, adam_betas=(0.9, 0.99))]
    learner = Learner(Layout((8, 8, 4)), learner_spec(configs))
    for step in range(3):
        learner.step(_batch(1, 4, seed=step), np.ones(1, bool))
    tensors, counters = learner.state()
    old = {name: t for name, t in tensors.items() if "power" not in name}  # written before they existed
    restored = Learner(Layout((8, 8, 4)), learner_spec(configs))
    restored.load_state(old, counters)
    assert torch.equal(restored.theta, learner.theta) and restored.steps.tolist() == [3]
    torch.testing.assert_close(restored.tensors["adam_beta1_power"], torch.tensor([0.9 ** 3]))
    torch.testing.assert_close(restored.tensors["adam_beta2_power"], torch.tensor([0.99 ** 3]))
    torch.testing.assert_close(learner.tensors["adam_beta2_power"], torch.tensor([0.99 ** 3]))
