"""TD targets, losses, per-agent Adam and clipping, target syncs and divergence."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lunar_dqn.config import Config
from lunar_dqn.learner import Learner, done_flags, td_loss, td_targets
from lunar_dqn.networks import Layout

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
    learner = Learner(layout, configs)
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
    learner = Learner(Layout((8, 8, 4)), configs)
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
    learner = Learner(Layout((8, 4, 4)), configs)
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
    la, lb = Learner(Layout((8, 8, 4)), [a]), Learner(Layout((8, 8, 4)), [a.replace(double_dqn=False)])
    with torch.no_grad():  # make online and target differ so that double DQN matters
        la.target.mul_(-1.0)
        lb.target.mul_(-1.0)
    batch = _batch(1, 4)
    assert la.step(batch, np.ones(1, bool))[0] != pytest.approx(lb.step(batch, np.ones(1, bool))[0])
