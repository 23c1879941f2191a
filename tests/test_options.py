"""The options against the swings (issue 20), each off by default: LayerNorm in the hidden layers
and a dueling head (the batched forward against ``nn`` modules, the written-out backward against
autograd), a learning-rate schedule and Polyak-averaged evaluation weights (against their
formulas); and with all four on, what every run guarantees: the same agent alone or in a
population, compiled or eager, and exact resume."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import TINY, stop_at_evaluation

import lunar_dqn
from lunar_dqn.config import Config, make_config
from lunar_dqn.core.learner import Learner, learning_rate_factor
from lunar_dqn.core.networks import Layout
from lunar_dqn.errors import ConfigError
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint
from lunar_dqn.training import compiling
from lunar_dqn.training.population import learner_spec

ALL_ON = dict(layer_norm=True, dueling=True, learning_rate_schedule="cosine", learning_rate_floor=0.2,
              eval_average=0.05)

OPTIONS = [(False, False), (True, False), (False, True), (True, True)]


@pytest.mark.parametrize(("layer_norm", "dueling"), OPTIONS)
def test_the_written_out_backward_equals_autograd(layer_norm: bool, dueling: bool):
    layout = Layout((8, 16, 12, 4), layer_norm=layer_norm, dueling=dueling)
    theta = layout.init([0, 1, 2]).double()
    torch.manual_seed(0)
    theta += 0.1 * torch.randn_like(theta)  # gains and shifts away from 1 and 0
    x = torch.randn(3, 7, 8, dtype=torch.float64)
    weights = torch.randn(3, 7, 4, dtype=torch.float64)  # a loss: Σ weights · Q
    leaf = theta.clone().requires_grad_(True)
    (layout.forward(layout.unpack(leaf), x) * weights).sum().backward()
    q, cache = layout.forward_cached(layout.unpack(theta), x)
    torch.testing.assert_close(q, layout.forward(layout.unpack(theta), x))
    torch.testing.assert_close(layout.backward(layout.unpack(theta), cache, weights), leaf.grad, rtol=1e-9, atol=1e-9)


def test_layer_norm_and_dueling_equal_nn_modules():
    torch.manual_seed(0)
    layout = Layout((8, 16, 4), layer_norm=True, dueling=True)
    linear1, norm, linear2 = torch.nn.Linear(8, 16), torch.nn.LayerNorm(16), torch.nn.Linear(16, 5)
    with torch.no_grad():
        norm.weight.uniform_(0.5, 1.5)
        norm.bias.uniform_(-0.5, 0.5)
    row = torch.cat([linear1.weight.t().reshape(-1), linear1.bias, norm.weight, norm.bias,
                     linear2.weight.t().reshape(-1), linear2.bias]).detach()
    assert row.numel() == layout.size
    x = torch.randn(1, 6, 8)
    out = linear2(torch.relu(norm(linear1(x[0]))))
    want = out[:, :1] + out[:, 1:] - out[:, 1:].mean(dim=1, keepdim=True)
    torch.testing.assert_close(layout.forward(layout.unpack(row[None]), x)[0], want.detach(), rtol=1e-5, atol=1e-6)


def test_options_change_the_parameter_count_and_init():
    plain, both = Layout((8, 16, 4)), Layout((8, 16, 4), layer_norm=True, dueling=True)
    assert plain.size == 8 * 16 + 16 + 16 * 4 + 4
    assert both.size == 8 * 16 + 16 + 2 * 16 + 16 * 5 + 5
    gain, shift = both.norms[0]
    row = both.init([3])[0]
    assert torch.all(row[gain] == 1) and torch.all(row[shift] == 0)
    # the plain layout's initial weights are those it always had (the first layer's draws agree)
    torch.testing.assert_close(plain.init([3])[0][:8 * 16 + 16], row[:8 * 16 + 16], rtol=0, atol=0)


def test_learning_rate_schedules_follow_their_formulas():
    f = np.array([0.0, 0.25, 0.5, 1.0, 1.5])
    assert learning_rate_factor("constant", 0.1, f).tolist() == [1.0] * 5
    np.testing.assert_allclose(learning_rate_factor("linear", 0.1, f), [1.0, 0.775, 0.55, 0.1, 0.1])
    np.testing.assert_allclose(learning_rate_factor("cosine", 0.1, f),
                               [1.0, 0.1 + 0.9 * (1 + math.cos(math.pi / 4)) / 2, 0.55, 0.1, 0.1])
    with pytest.raises(ConfigError, match="learning_rate_schedule='step' is invalid"):
        make_config("default", overrides={"learning_rate_schedule": "step"})
    with pytest.raises(ConfigError, match="learning_rate_floor"):
        make_config("default", overrides={"learning_rate_floor": 0})
    with pytest.raises(ConfigError, match="eval_average"):
        make_config("default", overrides={"eval_average": 1.0})


def _batch(k: int, seed: int) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {"obs": torch.randn(k, 16, 8, generator=g), "next_obs": torch.randn(k, 16, 8, generator=g),
            "action": torch.randint(0, 4, (k, 16), generator=g), "reward": torch.randn(k, 16, generator=g),
            "done": torch.zeros(k, 16)}


def test_a_scheduled_learning_rate_steps_as_that_rate_would_and_the_average_follows_its_formula():
    base = Config(hidden_sizes=(16,), batch_size=16, learning_starts=16, learning_rate=1e-3, layer_norm=False,
                  dueling=False, eval_average=0.0)
    scheduled = base.replace(learning_rate_schedule="linear", learning_rate_floor=0.5, eval_average=0.25)
    layout = Layout((8, 16, 4))
    # agent 0 scheduled and averaged, agent 1 neither: at half the budget agent 0 steps at 0.75 α
    learner = Learner(layout, learner_spec([scheduled, base.replace(seed=1)]))
    fixed = Learner(layout, learner_spec([base.replace(learning_rate=0.75e-3), base.replace(seed=1)]))
    learner.set_learning_rates(np.array([0.5, 0.5]))
    torch.testing.assert_close(learner.hyper["lr"].view(-1), torch.tensor([0.75e-3, 1e-3]))
    average = learner.theta.clone()
    for step in range(5):
        learner.step(_batch(2, step), np.ones(2, bool))
        fixed.step(_batch(2, step), np.ones(2, bool))
        average[0] += 0.25 * (learner.theta[0] - average[0])
    torch.testing.assert_close(learner.theta, fixed.theta, rtol=1e-6, atol=1e-7)
    torch.testing.assert_close(learner.evaluated[0], average[0], rtol=1e-6, atol=1e-7)
    assert torch.equal(learner.evaluated[1], learner.theta[1])  # eval_average 0: θ itself
    assert not torch.equal(learner.evaluated[0], learner.theta[0])


def test_the_options_compiled_equal_them_eager():
    if compiling.compile_works():
        pytest.skip(f"torch.compile does not work here: {compiling.compile_works()}")
    # the smallest graph with every option's code: one hidden layer, one gradient step per call
    base = Config(hidden_sizes=(16,), batch_size=16, learning_starts=16, **ALL_ON)
    configs = [base, base.replace(seed=1, eval_average=0.0, learning_rate_schedule="constant")]
    layout = Layout((8, 16, 4), layer_norm=base.layer_norm, dueling=base.dueling)
    spec = learner_spec(configs)
    eager, compiled = Learner(layout, spec), Learner(layout, spec, step_fn=compiling.compiled_step())
    for step in range(3):
        for learner in (eager, compiled):
            learner.set_learning_rates(np.array([step / 3, step / 3]))
            learner.step(_batch(2, step), np.ones(2, bool))
    assert not torch.equal(eager.theta, Learner(layout, learner_spec(configs)).theta)
    torch.testing.assert_close(compiled.theta, eager.theta, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(compiled.evaluated, eager.evaluated, rtol=1e-5, atol=1e-6)


def _options(**extra) -> Config:
    return make_config("default", overrides={**TINY, **ALL_ON, "env_steps": 2000, "eval_every": 500,
                                             "eval_episodes": 2, **extra})


def _logs(run: Path) -> tuple[list[str], list[str]]:
    def strip(name: str) -> list[str]:  # rows without their wall-clock columns
        lines = (run / name).read_text().splitlines()
        header = lines[0].split(",")
        keep = [i for i, col in enumerate(header) if col not in ("wall_s", "eval_s")]
        return [",".join(line.split(",")[i] for i in keep) for line in lines]
    return strip(rundir.EPISODES), strip(rundir.EVALUATIONS)


def _population() -> list[Config]:
    """The options' agent (seed 0) and one with the same network but a linear schedule and no
    averaged weights (seed 1): the network's options are shared by a population, the rest not."""
    return [_options(), _options(seed=1, eval_average=0.0, learning_rate_schedule="linear")]


@pytest.fixture(scope="module")
def with_options(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The uninterrupted run of :func:`_population`."""
    run = tmp_path_factory.mktemp("options") / "pop"
    lunar_dqn.train(_population(), run)
    return run


def test_with_every_option_an_agent_alone_is_the_agent_in_a_population(with_options: Path, tmp_path: Path):
    lunar_dqn.train(_options(), tmp_path / "alone")
    episodes, evaluations = _logs(tmp_path / "alone")
    pop_episodes, pop_evaluations = _logs(with_options)
    assert episodes[1:] == [row for row in pop_episodes[1:] if row.startswith("0,")]
    assert evaluations[1:] == [row for row in pop_evaluations[1:] if row.startswith("0,")]
    assert torch.equal(lunar_dqn.load(tmp_path / "alone").theta, lunar_dqn.load(with_options, agent=0).theta)
    # the model file holds the dueling, LayerNorm network and acts as the run's test did
    policy = lunar_dqn.load(tmp_path / "alone")
    assert policy.layout.dueling and policy.layout.layer_norm and policy.q_values(np.zeros((2, 8))).shape == (2, 4)
    test = json.loads((tmp_path / "alone" / rundir.TEST).read_text())["agents"][0]
    again = lunar_dqn.evaluate(policy, trials=1, episodes=3)[0]
    assert again["rewards"] == test["rewards"]


def test_with_every_option_a_cut_run_resumes_exactly(with_options: Path, tmp_path: Path):
    cut = lunar_dqn.train(_population(), tmp_path / "cut", on_evaluation=stop_at_evaluation(2))
    assert cut.interrupted
    tensors, _ = load_checkpoint(tmp_path / "cut" / rundir.CHECKPOINT)
    assert not torch.equal(tensors["average"][0], tensors["theta"][0])  # the cut needs the average
    lunar_dqn.resume(tmp_path / "cut")
    assert _logs(tmp_path / "cut") == _logs(with_options)
    for k in range(2):
        assert torch.equal(lunar_dqn.load(tmp_path / "cut", agent=k).theta, lunar_dqn.load(with_options, agent=k).theta)
