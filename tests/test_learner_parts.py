"""The learner's parts, each against what it promises, agent by agent: the learning-rate
schedules by hand, both Adams against ``torch.optim.Adam``, clipping and the divergence flags on
gradients of known norms, the whole step against autograd (weighted, n-step, double, with and
without a target network), a mixed population against each agent alone, ``learn``'s masks,
target periods, the evaluated (averaged) weights, ``warm_up`` and a checkpoint's round trip."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from lunar_dqn.core.learner import (
    Learner,
    LearnerSpec,
    adam_formula,
    apply_gradient,
    fused_adam,
    gradient_steps,
    learning_rate_factor,
    td_loss,
    td_targets,
)
from lunar_dqn.core.networks import Layout

LAYOUT = Layout((8, 6, 4))
PER_AGENT = [f.name for f in dataclasses.fields(LearnerSpec) if f.name not in ("double_dqn", "loss")]


def spec(k: int, **values) -> LearnerSpec:
    """K agents' values: these defaults, or ``values``."""
    base = dict(seeds=np.arange(k), learning_rate=np.full(k, 1e-2), lr_schedule=(("constant", 0.0),) * k,
                adam_betas=np.tile([0.9, 0.999], (k, 1)), adam_eps=np.full(k, 1e-8), gamma=np.full(k, 0.9),
                max_grad_norm=np.zeros(k), divergence_loss=np.full(k, 1e9), target_update=np.full(k, 10),
                target_tau=np.ones(k), eval_average=np.zeros(k), double_dqn=False, loss="mse")
    base.update(values)
    return LearnerSpec(**base)


def alone(population: LearnerSpec, k: int) -> LearnerSpec:
    """Agent ``k`` of ``population`` as a population of one."""
    return dataclasses.replace(population, **{name: getattr(population, name)[k:k + 1] for name in PER_AGENT})


def batch(k: int, b: int = 6, seed: int = 0, horizon: bool = False, weight: bool = False) -> dict[str, torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    out = {"obs": torch.randn(k, b, 8, generator=gen), "next_obs": torch.randn(k, b, 8, generator=gen),
           "action": torch.randint(0, 4, (k, b), generator=gen), "reward": 3 * torch.randn(k, b, generator=gen),
           "done": (torch.rand(k, b, generator=gen) < 0.3).float()}
    if horizon:
        out["horizon"] = torch.randint(1, 4, (k, b), generator=gen).float()
    if weight:
        out["weight"] = torch.rand(k, b, generator=gen) * 2
    return out


def stale_target(learner: Learner, seed: int = 7) -> None:
    """Make every agent's target row differ from θ (as between two syncs)."""
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        learner.target.add_(0.3 * torch.randn(learner.target.shape, generator=gen))


# --- the learning rate ----------------------------------------------------------------------------

def test_learning_rate_factors_by_hand_clipped_to_the_budget():
    assert learning_rate_factor("linear", 0.1, 0.25) == pytest.approx(1 - 0.9 * 0.25)
    assert learning_rate_factor("cosine", 0.1, 0.25) == pytest.approx(0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi / 4)))
    for kind in ("linear", "cosine"):
        assert learning_rate_factor(kind, 0.1, 0.0) == pytest.approx(1.0)
        assert learning_rate_factor(kind, 0.1, 1.0) == pytest.approx(0.1)
        assert learning_rate_factor(kind, 0.1, -0.5) == pytest.approx(1.0)   # before the start: the start's
        assert learning_rate_factor(kind, 0.1, 1.5) == pytest.approx(0.1)    # past the budget: the floor
    np.testing.assert_allclose(learning_rate_factor("linear", 0.2, np.array([0.0, 0.5, 2.0])), [1.0, 0.6, 0.2])
    np.testing.assert_array_equal(learning_rate_factor("constant", 0.2, np.array([0.0, 0.5, 2.0])), [1, 1, 1])
    assert learning_rate_factor("constant", 0.2, 0.7) == 1.0


def test_each_agents_rate_follows_its_own_schedule_and_a_constant_one_stays_exact():
    s = spec(3, learning_rate=np.array([1e-2, 2e-2, 4e-2]),
             lr_schedule=(("constant", 0.0), ("linear", 0.1), ("cosine", 0.0)))
    learner = Learner(LAYOUT, s)
    learner.set_learning_rates(np.array([0.5, 0.25, 0.5]))
    expected = [1e-2, 2e-2 * (1 - 0.9 * 0.25), 4e-2 * 0.5]
    assert learner.hyper["lr"].view(-1).tolist() == [float(np.float32(x)) for x in expected]
    # a population whose only agent has a schedule
    single = Learner(LAYOUT, spec(1, lr_schedule=(("linear", 0.1),)))
    single.set_learning_rates(np.array([0.5]))
    assert single.hyper["lr"].view(-1).tolist() == [float(np.float32(1e-2 * 0.55))]


# --- Adam ----------------------------------------------------------------------------------------

ADAM_SPEC = dict(learning_rate=np.array([1e-2, 1e-2, 3e-3, 1e-2]),
                 adam_betas=np.array([[0.9, 0.999], [0.9, 0.999], [0.5, 0.9], [0.9, 0.999]]),
                 adam_eps=np.array([1e-8, 1e-8, 0.1, 1e-8]),
                 lr_schedule=(("constant", 0.0), ("constant", 0.0), ("constant", 0.0), ("linear", 0.1)))


def _adam_references(learner: Learner, fused: bool) -> list[torch.optim.Adam]:
    """One ``torch.optim.Adam`` per agent at its values: as given (the fused kernel takes Python
    floats), or as the float32 the formula reads from the learner's tensors."""
    def value(x: float) -> float:
        return float(x) if fused else float(np.float32(x))
    return [torch.optim.Adam([learner.theta[k].clone()], lr=value(ADAM_SPEC["learning_rate"][k]),
                             betas=tuple(value(b) for b in ADAM_SPEC["adam_betas"][k]),
                             eps=value(ADAM_SPEC["adam_eps"][k]), fused=fused, foreach=False if not fused else None)
            for k in range(learner.theta.shape[0])]


def _masks_and_grads(steps: int, size: int):
    gen = torch.Generator().manual_seed(3)
    for t in range(steps):
        yield t, torch.tensor([True, t % 2 == 0, True, t != 2]), torch.randn(4, size, generator=gen)


def test_the_eager_adam_is_torchs_fused_adam_per_agent_bit_for_bit_at_each_agents_rate():
    # agents 0 and 1 share (lr, betas, eps) and so a kernel call; agent 2 has its own betas and a large ε;
    # agent 3's rate follows a linear schedule; agent 1 sits out every other step, agent 3 step 2
    learner = Learner(LAYOUT, spec(4, **ADAM_SPEC))
    refs = _adam_references(learner, fused=True)
    for t, mask, grad in _masks_and_grads(6, LAYOUT.size):
        learner.set_learning_rates(np.full(4, t / 5))
        scheduled = 1e-2 * learning_rate_factor("linear", 0.1, t / 5)
        refs[3].param_groups[0]["lr"] = 1e-2 if t == 0 else float(np.float32(scheduled))  # the float32 rate it is
        fused_adam(learner.rules, learner.tensors, learner.hyper, grad, mask)
        for k, opt in enumerate(refs):
            if mask[k]:
                opt.param_groups[0]["params"][0].grad = grad[k].clone()
                opt.step()
    for k, opt in enumerate(refs):
        assert torch.equal(learner.theta[k], opt.param_groups[0]["params"][0]), k
    assert learner.steps.tolist() == [6, 3, 6, 5]
    betas = ADAM_SPEC["adam_betas"]
    torch.testing.assert_close(learner.tensors["adam_beta1_power"],
                               torch.tensor(betas[:, 0] ** learner.steps, dtype=torch.float32))
    torch.testing.assert_close(learner.tensors["adam_beta2_power"],
                               torch.tensor(betas[:, 1] ** learner.steps, dtype=torch.float32))


def test_an_eager_step_takes_its_bias_corrections_from_the_step_count_not_the_kept_powers():
    # the fused kernel computes β1ᵗ, β2ᵗ from the step count (an eager run's checkpoint may lack the
    # kept powers, load_state's docstring); only the compiled formula reads them
    learner, twin = Learner(LAYOUT, spec(2)), Learner(LAYOUT, spec(2))
    for step in range(3):
        b = batch(2, seed=step)
        learner.step(b, np.ones(2, bool))
        twin.step(b, np.ones(2, bool))
        twin.tensors["adam_beta1_power"].fill_(0.5)
        twin.tensors["adam_beta2_power"].fill_(0.5)
    assert torch.equal(learner.theta, twin.theta)


def test_the_compiled_steps_adam_formula_is_torchs_adam_per_agent_run_eager():
    learner = Learner(LAYOUT, spec(4, **{**ADAM_SPEC, "lr_schedule": (("constant", 0.0),) * 4}))
    refs = _adam_references(learner, fused=False)
    for _, mask, grad in _masks_and_grads(6, LAYOUT.size):
        before = learner.theta.clone()
        adam_formula(learner.rules, learner.tensors, learner.hyper, grad, mask)
        assert torch.equal(learner.theta[~mask], before[~mask])
        for k, opt in enumerate(refs):
            if mask[k]:
                opt.param_groups[0]["params"][0].grad = grad[k].clone()
                opt.step()
    for k, opt in enumerate(refs):
        torch.testing.assert_close(learner.theta[k], opt.param_groups[0]["params"][0], rtol=1e-5, atol=1e-7)
        state = opt.state[opt.param_groups[0]["params"][0]]
        torch.testing.assert_close(learner.tensors["adam_m"][k], state["exp_avg"], rtol=1e-5, atol=1e-8)
        torch.testing.assert_close(learner.tensors["adam_v"][k], state["exp_avg_sq"], rtol=1e-5, atol=1e-10)
    assert learner.steps.tolist() == [6, 3, 6, 5]
    torch.testing.assert_close(learner.tensors["adam_beta2_power"],
                               torch.tensor(ADAM_SPEC["adam_betas"][:, 1] ** learner.steps, dtype=torch.float32))


# --- the tail of a step: clipping, divergence, averaging ----------------------------------------------

def test_a_gradient_is_clipped_by_its_own_agents_norm_and_a_loss_at_its_limit_still_steps():
    k, size = 7, 5
    learner = Learner(LAYOUT, spec(k, max_grad_norm=np.array([1.0, 10.0, 0.0, 1.0, 1.0, 1.0, 1.0]),
                                   divergence_loss=np.array([1e9, 1e9, 1e9, 2.5, 2.5, 1e9, 1e9]),
                                   eval_average=np.array([0.25, 0, 0, 0, 0, 0, 0])))
    grad = torch.ones(k, size)
    grad[0] *= 5.0 / math.sqrt(size)            # norm 5 past a max of 1: scaled by 1 / (5 + 1e-6)
    grad[1] *= 5e-7 / math.sqrt(size)           # a norm below the clip's 1e-6: left as it is
    grad[2] *= 3.0 / math.sqrt(size)            # max 0: never clipped
    grad[5, 0] = float("inf")                   # a gradient that is not finite
    loss = torch.tensor([1.0, 1.0, 1.0, 2.5, 2.500001, 1.0, 1.0])  # agent 3 at its limit, agent 4 past it
    mask = torch.tensor([True, True, True, True, True, True, False])  # agent 6 not asked
    seen = {}

    def adam(rules, state, hyper, clipped, stepping):
        seen.update(grad=clipped.clone(), stepping=stepping.clone())
        state["theta"].add_(torch.where(stepping.unsqueeze(1), 1.0, 0.0))

    state = {"theta": torch.zeros(k, size), "diverged": torch.zeros(k, dtype=torch.bool),
             "average": torch.full((k, size), 2.0)}
    stepped = apply_gradient(learner.rules, state, learner.hyper, grad, loss, mask, adam)
    assert stepped.tolist() == seen["stepping"].tolist() == [True, True, True, True, False, False, False]
    assert state["diverged"].tolist() == [False, False, False, False, True, True, False]
    torch.testing.assert_close(seen["grad"][0], grad[0] / (5.0 + 1e-6), rtol=1e-6, atol=0)
    assert torch.equal(seen["grad"][1], grad[1]) and torch.equal(seen["grad"][2], grad[2])
    # the averaged weights move towards θ by each agent's own rate, only where it stepped
    assert torch.equal(state["average"][0], torch.full((size,), 2.0 + 0.25 * (1.0 - 2.0)))
    assert torch.equal(state["average"][4:], torch.full((3, size), 2.0))


def test_evaluated_weights_are_each_agents_polyak_average_or_its_weights():
    s = spec(2, eval_average=np.array([0.25, 0.0]), target_update=np.zeros(2, dtype=np.int64))
    learner = Learner(LAYOUT, s)
    average = learner.theta[0].clone()
    for step in range(4):
        learner.step(batch(2, seed=step), np.ones(2, bool))
        average = average + 0.25 * (learner.theta[0] - average)
        torch.testing.assert_close(learner.evaluated[0], average, rtol=1e-6, atol=1e-7)
        assert torch.equal(learner.evaluated[1], learner.theta[1])
    assert not torch.equal(learner.evaluated[0], learner.theta[0])
    assert torch.equal(Learner(LAYOUT, spec(2)).evaluated, Learner(LAYOUT, spec(2)).theta)


# --- the whole step against autograd -------------------------------------------------------------------

def _autograd_step(param: torch.Tensor, target: torch.Tensor | None, b: dict[str, torch.Tensor], gamma: float,
                   loss_kind: str, double: bool, max_norm: float, opt: torch.optim.Adam) -> float:
    """One agent's step, written the textbook way with autograd: ``param`` ``(1, P)``."""
    online = LAYOUT.unpack(param)
    q = LAYOUT.forward(online, b["obs"]).gather(2, b["action"].unsqueeze(2)).squeeze(2)
    with torch.no_grad():
        fixed = LAYOUT.unpack(param.detach())
        next_q = LAYOUT.forward(fixed if target is None else LAYOUT.unpack(target), b["next_obs"])
        if double:
            value = next_q.gather(2, LAYOUT.forward(fixed, b["next_obs"]).argmax(2, keepdim=True)).squeeze(2)
        else:
            value = next_q.max(2).values
        y = b["reward"] + gamma ** b.get("horizon", torch.ones_like(b["reward"])) * (1 - b["done"]) * value
    if loss_kind == "mse":
        per = (q - y).square()
    else:
        per = torch.nn.functional.huber_loss(q, y, reduction="none", delta=1.0)
    loss = (b.get("weight", torch.ones_like(per)) * per).mean()
    opt.zero_grad()
    loss.backward()
    if max_norm > 0:
        torch.nn.utils.clip_grad_norm_([param], max_norm)
    opt.step()
    return loss.item()


@pytest.mark.parametrize(("loss_kind", "double", "period", "weight", "horizon", "max_norm"), [
    ("huber", True, 10, True, True, 0.5), ("mse", False, 0, True, False, 0.0),
    ("huber", False, 0, False, True, 10.0), ("mse", True, 10, False, False, 0.0), ("mse", True, 0, True, True, 1.0)])
def test_a_step_equals_autograd_on_the_textbook_loss(loss_kind, double, period, weight, horizon, max_norm):
    s = spec(1, gamma=np.array([0.8]), target_update=np.array([period]), max_grad_norm=np.array([max_norm]),
             double_dqn=double, loss=loss_kind)
    learner = Learner(LAYOUT, s)
    stale_target(learner)
    param = learner.theta.clone().requires_grad_(True)
    opt = torch.optim.Adam([param], lr=1e-2, betas=(0.9, 0.999), eps=1e-8, fused=True)
    target = learner.target.clone() if period else None
    for step in range(4):
        b = batch(1, seed=step, horizon=horizon, weight=weight)
        got = learner.step(b, np.ones(1, bool))[0]
        assert got == pytest.approx(_autograd_step(param, target, b, 0.8, loss_kind, double, max_norm, opt),
                                    rel=1e-5)
    torch.testing.assert_close(learner.theta, param.detach(), rtol=1e-4, atol=1e-6)


def test_each_agent_of_a_mixed_population_steps_as_it_would_alone():
    # with and without a target network side by side (the mixed bootstrap), each its own γ and clip,
    # one with averaged evaluation weights; n-step and weighted batches, double DQN
    s = spec(3, gamma=np.array([0.9, 0.5, 0.99]), target_update=np.array([0, 10, 0]),
             max_grad_norm=np.array([0.0, 1.0, 0.5]), eval_average=np.array([0.0, 0.1, 0.0]), double_dqn=True,
             loss="huber")
    population = Learner(LAYOUT, s)
    singles = [Learner(LAYOUT, alone(s, k)) for k in range(3)]
    stale_target(population)
    for k, single in enumerate(singles):
        with torch.no_grad():
            single.target.copy_(population.target[k:k + 1])
    for step in range(4):
        b = batch(3, seed=step, horizon=True, weight=True)
        losses = population.step(b, np.ones(3, bool))
        for k, single in enumerate(singles):
            assert losses[k] == single.step({n: v[k:k + 1] for n, v in b.items()}, np.ones(1, bool))[0]
    for k, single in enumerate(singles):
        assert torch.equal(population.theta[k], single.theta[0]), k
        assert torch.equal(population.evaluated[k], single.evaluated[0]), k


def test_td_losses_and_n_step_targets_by_hand():
    pred, target = torch.tensor([[1.0, -1.0, 0.5]]), torch.tensor([[0.5, 1.0, 0.5]])
    torch.testing.assert_close(td_loss(pred, target, "mse"), torch.tensor([(0.25 + 4 + 0) / 3]))
    torch.testing.assert_close(td_loss(pred, target, "huber"), torch.tensor([(0.125 + 1.5 + 0) / 3]))
    # r + γ^m (1 - done) max Q(s′): m = 1, 2, 3 steps on
    y = td_targets(torch.ones(1, 3), torch.zeros(1, 3), torch.tensor([[0.9]]), torch.full((1, 3, 2), 5.0),
                   horizon=torch.tensor([[1.0, 2.0, 3.0]]))
    torch.testing.assert_close(y, torch.tensor([[1 + 0.9 * 5, 1 + 0.81 * 5, 1 + 0.729 * 5]]))


# --- learn's masks, target periods -------------------------------------------------------------------

def test_learn_leaves_out_the_steps_no_agent_takes_and_marks_them_nan():
    b = {name: torch.stack([value, batch(2, seed=1)[name], batch(2, seed=2)[name]])
         for name, value in batch(2, seed=0).items()}
    mask = np.array([[True, False], [False, False], [False, True]])
    learner, twin = Learner(LAYOUT, spec(2)), Learner(LAYOUT, spec(2))
    losses, errors = learner.learn(b, mask)
    assert losses.shape == (3, 2) and losses.dtype == np.float64
    assert np.isfinite(losses[[0, 2], [0, 1]]).all() and np.isnan(losses[[0, 1, 1, 2], [1, 0, 1, 0]]).all()
    assert errors.shape == (3, 2, 6) and errors.dtype == np.float32
    assert np.isnan(errors[1]).all() and np.isfinite(errors[[0, 2]]).all()
    # the same as the two steps taken alone
    pick = [0, 2]
    twin_losses, twin_errors = twin.learn({name: value[pick] for name, value in b.items()}, mask[pick])
    np.testing.assert_array_equal(losses[pick], twin_losses)
    np.testing.assert_array_equal(errors[pick], twin_errors)
    assert torch.equal(learner.theta, twin.theta)
    # no agent at all: nothing moves, every loss and error NaN
    before = learner.theta.clone()
    losses, errors = learner.learn(b, np.zeros((3, 2), bool))
    assert torch.equal(learner.theta, before)
    assert losses.shape == (3, 2) and np.isnan(losses).all()
    assert errors.shape == (3, 2, 6) and errors.dtype == np.float32 and np.isnan(errors).all()


def test_a_target_sync_is_due_where_a_multiple_of_the_agents_period_was_passed():
    learner = Learner(LAYOUT, spec(4, target_update=np.array([0, 1, 4, 10])))
    assert learner.due_for_sync(np.array([8, 8, 8, 8])).tolist() == [False, True, True, False]
    assert learner.due_for_sync(np.array([9, 9, 9, 9])).tolist() == [False, True, False, False]
    assert learner.due_for_sync(np.array([12, 12, 12, 12]), np.array([9, 9, 9, 9])).tolist() == \
        [False, True, True, True]
    assert learner.due_for_sync(np.array([9, 9, 9, 9]), np.array([3, 3, 3, 3])).tolist() == \
        [False, True, True, False]


# --- warm_up, checkpoints ---------------------------------------------------------------------------

def test_warm_up_runs_the_step_on_copies_with_no_agent_stepping():
    calls = []

    def step_fn(rules, state, hyper, batches, mask):
        calls.append(mask.clone())
        state["theta"].add_(1.0)       # whatever it does to its state stays there
        return gradient_steps(rules, state, hyper, batches, mask)

    learner = Learner(LAYOUT, spec(2), step_fn=step_fn)
    before = {name: value.clone() for name, value in learner.tensors.items()}
    learner.warm_up({name: value.unsqueeze(0).expand(3, *value.shape) for name, value in batch(2).items()})
    assert len(calls) == 1 and calls[0].shape == (3, 2) and calls[0].dtype == torch.bool and not calls[0].any()
    for name, value in learner.tensors.items():
        assert torch.equal(value, before[name]), name


def test_a_checkpoint_restores_every_agents_state_and_averages():
    s = spec(2, eval_average=np.array([0.25, 0.0]), adam_betas=np.array([[0.9, 0.99], [0.5, 0.9]]))
    learner = Learner(LAYOUT, s)
    for step in range(3):
        b = batch(2, seed=step)
        b["reward"][1, 0] = float("nan") if step == 2 else b["reward"][1, 0]  # agent 1 diverges at the third
        learner.step(b, np.ones(2, bool))
    learner.sync_target(np.array([True, False]))
    tensors, counters = learner.state()
    assert "average" in tensors and "average" not in Learner(LAYOUT, spec(2)).state()[0]
    restored = Learner(LAYOUT, s)
    restored.load_state(tensors, counters)
    for name, value in learner.tensors.items():
        assert torch.equal(restored.tensors[name], value), name
    assert restored.diverged.tolist() == [False, True] and restored.steps.tolist() == [3, 2]
    # a checkpoint written before the averages were kept starts them at θ
    older = Learner(LAYOUT, s)
    older.load_state({name: value for name, value in tensors.items() if name != "average"}, counters)
    assert torch.equal(older.tensors["average"], learner.theta)
