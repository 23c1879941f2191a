"""Training that stops when it has landed (``stop_when_solved``), and exploration counted in env
steps (``epsilon_steps``): per agent, confirmed on other fresh seeds, the confirmed weights
saved and tested, resumable exactly, off in the paper preset."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from conftest import TINY, stop_at_evaluation

import lunar_dqn
from lunar_dqn.config import Config, make_config
from lunar_dqn.core.evaluate import confirm_seeds, eval_seeds, validation_seeds
from lunar_dqn.core.evaluate import test_seeds as seeds_of_the_test
from lunar_dqn.errors import ConfigError
from lunar_dqn.io import rundir
from lunar_dqn.training.population import epsilon_schedule

ALWAYS, NEVER = -1e9, 1e9  # solve thresholds every evaluation reaches, and none


def _config(**changes) -> Config:
    values = {**TINY, "stop_when_solved": True, "confirm_episodes": 2, "env_steps": 3000, "checkpoint_every": 2,
              "epsilon_steps": 750,  # ε in env steps: a run capped at 1000 explores as one capped at 3000
              "confirm_margin": 0.0}
    return make_config("default", overrides={**values, **changes})


def _csv(run: Path, name: str, drop: int) -> list[list[str]]:
    with (run / name).open() as handle:
        return [r[:-drop] for r in list(csv.reader(handle))[1:]]


def _entries(run: Path) -> list[dict]:
    return json.loads((run / rundir.TEST).read_text())["agents"]


def _evaluations(run: Path, agent: int = 0) -> list[tuple[int, float]]:
    ev = rundir.read_evaluations(run)[agent]
    return [(int(s), float(m)) for s, m in zip(ev["env_steps"], ev["mean_reward"], strict=True)]


def test_an_agent_stops_at_its_first_confirmed_evaluation_and_ships_those_weights(tmp_path: Path):
    solved = lunar_dqn.train(_config(solve_threshold=ALWAYS), tmp_path / "solved")
    assert solved.env_steps == [1000]  # the first evaluation (eval_every 1000), not the 3000 cap
    entry = _entries(tmp_path / "solved")[0]
    assert entry["stop_reason"] == "solved" and entry["tested_env_step"] == 1000
    assert entry["tested_weights"].startswith("confirmed solved (env step 1000")
    assert np.isfinite(entry["confirm_mean"]) and solved.tests[0] is not None  # tested, unlike a pruned agent
    # the weights saved and tested are the ones evaluated at 1000: a run that simply ends there
    plain = lunar_dqn.train(_config(stop_when_solved=False, env_steps=1000, keep_best=False), tmp_path / "plain")
    assert torch.equal(lunar_dqn.load(tmp_path / "solved").theta, lunar_dqn.load(tmp_path / "plain").theta)
    assert _csv(tmp_path / "solved", rundir.EPISODES, 1) == _csv(tmp_path / "plain", rundir.EPISODES, 1)
    assert solved.tests[0]["rewards"] == plain.tests[0]["rewards"]
    assert _entries(tmp_path / "plain")[0]["stop_reason"] == "budget"


def test_an_evaluation_whose_confirmation_disagrees_does_not_stop_the_agent(tmp_path: Path):
    # the first evaluation's mean and its confirmation's, from runs told to confirm there (a
    # threshold every evaluation reaches): a seed where the evaluation scored above its confirmation
    for seed in range(6):
        probe = tmp_path / f"probe{seed}"
        lunar_dqn.train(_config(seed=seed, solve_threshold=ALWAYS), probe)
        evaluated, confirmed = _evaluations(probe)[0][1], _entries(probe)[0]["confirm_mean"]
        if evaluated > confirmed:
            break
    else:
        pytest.fail("no seed of 6 evaluated above its confirmation; the test needs one")
    # a threshold between the two: the evaluation proposes a solve, the confirmation refuses it
    run = lunar_dqn.train(_config(seed=seed, solve_threshold=(evaluated + confirmed) / 2), tmp_path / "between")
    assert run.env_steps[0] > 1000
    entry = _entries(tmp_path / "between")[0]
    assert not (entry["stop_reason"] == "solved" and entry["tested_env_step"] == 1000)
    # the same evaluation as the probe's, logged as an evaluation (the confirmation is not a row)
    assert _csv(tmp_path / "between", rundir.EVALUATIONS, 2)[0] == _csv(probe, rundir.EVALUATIONS, 2)[0]
    assert len(_evaluations(tmp_path / "between")) > 1


def test_a_confirmation_must_clear_the_threshold_by_its_margin(tmp_path: Path):
    far = lunar_dqn.train(_config(solve_threshold=ALWAYS, confirm_margin=2 * NEVER), tmp_path / "far")
    assert far.env_steps == [3000] and _entries(tmp_path / "far")[0]["stop_reason"] == "budget"
    near = lunar_dqn.train(_config(solve_threshold=ALWAYS, confirm_margin=1.0), tmp_path / "near")
    assert near.env_steps == [1000]  # any confirmation clears -1e9 + 1


def test_a_solved_agent_stops_while_the_others_of_its_population_go_on(tmp_path: Path):
    pop = [_config(solve_threshold=ALWAYS), _config(seed=1, solve_threshold=NEVER)]
    result = lunar_dqn.train(pop, tmp_path / "pop", workers=1)
    assert result.env_steps == [1000, 3000]
    assert [e["stop_reason"] for e in _entries(tmp_path / "pop")] == ["solved", "budget"]
    alone = lunar_dqn.train(_config(seed=1, solve_threshold=NEVER), tmp_path / "alone")
    rows = _csv(tmp_path / "pop", rundir.EPISODES, 1)
    assert [r[1:] for r in rows if r[0] == "1"] == [r[1:] for r in _csv(tmp_path / "alone", rundir.EPISODES, 1)]
    assert alone.tests[0]["rewards"] == result.tests[1]["rewards"]


def test_a_run_cut_after_an_agent_solved_resumes_exactly(tmp_path: Path):
    pop = [_config(solve_threshold=ALWAYS), _config(seed=1, solve_threshold=NEVER)]
    reference = tmp_path / "reference"
    lunar_dqn.train(pop, reference, workers=1)
    cut = lunar_dqn.train(pop, tmp_path / "cut", workers=1, on_evaluation=stop_at_evaluation(2))
    assert cut.interrupted and cut.env_steps == [1000, 2000]
    done = lunar_dqn.resume(tmp_path / "cut")
    assert done.env_steps == [1000, 3000]
    for name, drop in ((rundir.EPISODES, 1), (rundir.EVALUATIONS, 2)):
        assert _csv(tmp_path / "cut", name, drop) == _csv(reference, name, drop)
    got, want = _entries(tmp_path / "cut"), _entries(reference)
    assert [a["rewards"] for a in got] == [a["rewards"] for a in want]
    assert [(a["stop_reason"], a["tested_weights"]) for a in got] == [(a["stop_reason"], a["tested_weights"])
                                                                      for a in want]
    for k in range(2):
        assert torch.equal(lunar_dqn.load(tmp_path / "cut", agent=k).theta, lunar_dqn.load(reference, agent=k).theta)


def test_the_confirmation_seeds_are_none_that_anything_else_plays():
    confirm = set(confirm_seeds(1000).tolist())
    for other in (eval_seeds(1000), validation_seeds(1000), seeds_of_the_test(10, 100).ravel()):
        assert not confirm & set(other.tolist())
    assert min(confirm) >= lunar_dqn.core.rng.TRAIN_SEED_LIMIT


def test_the_paper_preset_never_stops_on_a_solve():
    paper = make_config("paper")
    assert not paper.stop_when_solved and paper.epsilon_steps is None


def test_without_evaluations_nothing_stops_a_training_before_its_budget(tmp_path: Path):
    result = lunar_dqn.train(_config(solve_threshold=ALWAYS, eval_every=0, env_steps=1500), tmp_path / "run")
    assert result.env_steps == [1500] and _entries(tmp_path / "run")[0]["stop_reason"] == "budget"
    assert "stop_when_solved" in lunar_dqn.config.unused_keys(_config(eval_every=0))
    with pytest.raises(ConfigError, match="epsilon_steps=0 is invalid"):
        _config(epsilon_steps=0)


def test_epsilon_over_env_steps_does_not_depend_on_the_cap():
    steps = np.array([0, 500, 1000, 5000, 50_000])
    short, long = (epsilon_schedule([_config(env_steps=cap, epsilon_steps=1000)]) for cap in (3000, 300_000))
    zero = np.zeros_like(steps)
    assert np.array_equal(short(zero, steps), long(zero, steps))
    assert np.allclose(short(zero, steps), [1.0, 1.0 - 0.5 * 0.95, 0.05, 0.05, 0.05])
    # without epsilon_steps the horizon is a fraction of the budget, so the cap moves it
    a, b = (epsilon_schedule([_config(env_steps=cap, epsilon_steps=None)]) for cap in (3000, 300_000))
    assert not np.array_equal(a(zero, steps), b(zero, steps))
    # and a population may mix the two
    mixed = epsilon_schedule([_config(env_steps=3000, epsilon_steps=1000), _config(env_steps=3000, epsilon_steps=None)])
    both = mixed(np.zeros((2, 5), int), np.tile(steps, (2, 1)))
    assert np.array_equal(both[0], short(zero, steps)) and np.array_equal(both[1], a(zero, steps))


def test_progress_counts_a_solved_agents_budget_as_done():
    from lunar_dqn.training.budget import Budget
    from lunar_dqn.training.train_state import TrainState

    state = TrainState.new(2)
    state.env_steps[:] = [1000, 2500]
    state.solved_step[0] = 1000  # agent 0 stopped, solved, at 1,000 of its 3,000: the rest is done too
    budget = Budget(False, np.array([3000, 3000]))
    p = state.progress(budget, np.zeros(2), 0.0)
    assert (p.solved, p.done_units, p.total_units) == (1, 3000 + 2500, 6000)
    state.solved_step[0] = -1  # not solved: only what it stepped counts
    assert state.progress(budget, np.zeros(2), 0.0).done_units == 1000 + 2500


def test_the_first_confirmed_solve_ends_a_population_that_ships_it(tmp_path: Path):
    pop = [_config(seed=0, solve_threshold=NEVER, ship_first_solved=True),
           _config(seed=1, solve_threshold=ALWAYS, ship_first_solved=True),
           _config(seed=2, solve_threshold=NEVER, ship_first_solved=True)]
    result = lunar_dqn.train(pop, tmp_path / "pop", workers=1)
    assert result.env_steps == [1000, 1000, 1000] and not result.interrupted
    assert [t is not None for t in result.tests] == [False, True, False]  # only the shipped agent is tested
    assert [e["stop_reason"] for e in _entries(tmp_path / "pop")] == ["outrun", "solved", "outrun"]
    with pytest.raises(ConfigError, match="workers=1"):
        lunar_dqn.train(pop, tmp_path / "two", workers=2)
    with pytest.raises(ConfigError, match="set stop_when_solved: true"):
        _config(stop_when_solved=False, ship_first_solved=True)


def test_train_until_first_solved_says_which_agent_was_shipped_and_why(tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture[str]):
    from lunar_dqn.cli import main

    agents = [{**_config(seed=k, solve_threshold=t).to_dict()} for k, t in enumerate((NEVER, ALWAYS, NEVER))]
    (tmp_path / "pop.yaml").write_text(yaml.safe_dump({"agents": agents}))
    code = main(["train", "--config", str(tmp_path / "pop.yaml"), "--until-first-solved", "--out",
                 str(tmp_path / "run"), "--no-progress"])
    out = capsys.readouterr().out
    assert code == 0
    assert "confirmed solve at step 1,000, where training stopped" in out
    assert ("3 agents in one population: agent 1 (seed 1) was confirmed solved first, at 1,000 env steps, "
            "and is the one shipped and tested; the other 2 stopped untested") in out
    assert main(["train", "--config", str(tmp_path / "pop.yaml"), "--until-first-solved", "--workers", "2",
                 "--out", str(tmp_path / "w2"), "--no-progress"]) == 2
    assert "drop --workers 2" in capsys.readouterr().err and not (tmp_path / "w2").exists()
