"""Per-agent properties checked for every agent of a population whose agents differ (issue 30):
budget, γ (through n-step returns too), learning rate and its schedule, Adam's β and ε, τ,
target period, gradient clipping, learning start, training rhythm, ε schedule and stop rule. Each
agent of the population must equal the same agent trained alone, bit for bit, so that a value
taken from agent 0 (or any other agent) shows in every other agent; the same population cut before
its stop rule can fire and resumed, with every optional feature on, must equal it uncut."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import TINY, stop_at_evaluation

import lunar_dqn
from lunar_dqn.config import Config, make_config
from lunar_dqn.io import rundir
from lunar_dqn.training.population import epsilon_schedule

# short episodes (a time limit of 8 steps: every episode a truncation), so that 100-episode
# windows and stop rules are reached in a few thousand env steps; n-step returns, the options of
# issue 20, evaluations and keep_best all on
BASE = dict(TINY, hidden_sizes=[16], env_steps=None, episodes=110, env_kwargs={"max_episode_steps": 8}, n_step=3,
            learning_starts=64, train_every=8, gradient_steps=1, eval_every=300, eval_episodes=2, test_episodes=2,
            checkpoint_every=40, layer_norm=True, dueling=True, epsilon_schedule="linear", epsilon_fraction=0.4,
            compile="off")

# every number an agent may have of its own, different for each agent
AGENTS = [
    dict(seed=0),  # no stop rule: trains to its budget
    dict(seed=1, episodes=115, gamma=0.9, learning_rate=5e-4, target_update=50, target_tau=0.3, epsilon_start=0.7,
         epsilon_min=0.2, epsilon_fraction=0.2, stop_mean_reward=-1e9, learning_rate_schedule="cosine",
         eval_average=0.05, learning_starts=100, train_every=4, gradient_steps=2, adam_betas=[0.8, 0.99],
         adam_eps=1e-6),  # stops at episode 100
    dict(seed=2, episodes=105, gamma=0.95, learning_rate=2e-3, target_update=0, epsilon_start=0.9, epsilon_min=0.01,
         epsilon_fraction=0.6, stop_mean_reward=1e9, learning_rate_schedule="linear", learning_rate_floor=0.5,
         max_grad_norm=1.0, gradient_steps=3),  # its stop rule never fires
]


def _configs() -> list[Config]:
    return [make_config("default", overrides={**BASE, **agent}) for agent in AGENTS]


def _rows(run: Path, name: str, agent: int) -> list[list[str]]:
    """Agent ``agent``'s rows of a CSV log, wall-clock columns dropped, agent column left out."""
    lines = (run / name).read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, col in enumerate(header) if col not in ("wall_s", "eval_s", "agent")]
    return [[row[i] for i in keep] for row in (line.split(",") for line in lines[1:]) if row[0] == str(agent)]


@pytest.fixture(scope="module", autouse=True)
def _no_learning_curves():
    """The runs here leave no learning_curve.png (about 1 s a figure here; nothing reads it back)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr("lunar_dqn.io.plots.learning_curve", lambda *args, **kwargs: None)
        yield


@pytest.fixture(scope="module")
def population(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("per_agent") / "population"
    lunar_dqn.train(_configs(), run, workers=1)
    return run


def test_each_agent_has_its_own_budget_and_stop_rule(population: Path):
    episodes = [len(_rows(population, rundir.EPISODES, k)) for k in range(3)]
    assert episodes == [110, 100, 105]  # budget 110; stop rule at the 100th episode; budget 105


def test_each_agents_epsilon_is_its_own_schedule(population: Path):
    header = (population / rundir.EPISODES).read_text().splitlines()[0].split(",")
    for k, config in enumerate(_configs()):
        rows = _rows(population, rundir.EPISODES, k)
        column = [c for c in header if c not in ("wall_s", "eval_s", "agent")].index("epsilon")
        logged = np.array([float(r[column]) for r in rows])
        want = epsilon_schedule([config])(np.arange(len(rows)), np.zeros(len(rows)))
        np.testing.assert_allclose(logged, want, rtol=1e-5, atol=1e-6)  # the log keeps 6 digits


def test_every_agent_of_the_population_equals_itself_alone(population: Path, tmp_path: Path):
    for k, config in enumerate(_configs()):
        alone = tmp_path / f"alone{k}"
        lunar_dqn.train(config, alone, workers=1)
        for name in (rundir.EPISODES, rundir.EVALUATIONS):
            assert _rows(alone, name, 0) == _rows(population, name, k), (k, name)
        assert torch.equal(lunar_dqn.load(alone).theta, lunar_dqn.load(population, agent=k).theta), k
        assert rundir.read_test(alone)["agents"][0]["rewards"] == rundir.read_test(population)["agents"][k]["rewards"]


def test_a_cut_before_the_stop_rule_fires_resumes_to_the_same_run(population: Path, tmp_path: Path):
    """Cut inside an episode of the agent whose stop rule fires at its 100th episode (issue 30: the
    100-episode window must come back with the checkpoint, else it stops that many episodes late),
    with every option on; then the resumed run equals the uncut one, log for log and weight for
    weight. The cut is the first periodic evaluation (env step 300) at which that agent is mid-episode."""
    from lunar_dqn.io.checkpoint import load_checkpoint

    config = _configs()[0]
    ends = {int(row[2]) for row in (line.split(",") for line in
                                    (population / rundir.EPISODES).read_text().splitlines()[1:]) if row[0] == "1"}
    n = next(n for n in range(1, 4) if n * config.eval_every not in ends)
    cut = lunar_dqn.train(_configs(), tmp_path / "cut", workers=1, on_evaluation=stop_at_evaluation(n))
    assert cut.interrupted and cut.env_steps[1] == n * config.eval_every and 0 < cut.episodes[1] < 100
    tensors, state = load_checkpoint(tmp_path / "cut" / rundir.CHECKPOINT)
    in_flight = state["env_actions"] if "env_actions" in state else [[a] for a in state["actions"]]  # per env
    # what the cut needs: the window, an episode in flight, the averaged weights
    assert len(state["recent"][1]) == cut.episodes[1] and any(any(a) for a in in_flight)
    assert not torch.equal(tensors["average"][1], tensors["theta"][1])
    lunar_dqn.resume(tmp_path / "cut")
    for k in range(3):
        for name in (rundir.EPISODES, rundir.EVALUATIONS):
            assert _rows(tmp_path / "cut", name, k) == _rows(population, name, k), (k, name)
        assert torch.equal(lunar_dqn.load(tmp_path / "cut", agent=k).theta, lunar_dqn.load(population, agent=k).theta)
    assert [a["rewards"] for a in rundir.read_test(tmp_path / "cut")["agents"]] == \
        [a["rewards"] for a in rundir.read_test(population)["agents"]]
