"""Tuning: the trainer's evaluation hook, specs, grouping trials into populations, studies that
resume after SIGKILL, the report."""

from __future__ import annotations

import csv
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import optuna  # in the dev extra: CI must run these tests, not skip them
import pytest
import torch
import yaml

import lunar_dqn
from lunar_dqn.apps.tune import parse_tune_spec, report, run_study
from lunar_dqn.apps.tune.spec import CLOCK_NEVER_US, TuneSpecError
from lunar_dqn.apps.tune.study import counted, recover
from lunar_dqn.cli import main
from lunar_dqn.cli.tune import OLD_FORM_NOTE
from lunar_dqn.config import Config, make_config
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint

# CartPole trains in seconds; a spec made of these learns something by 3000 env steps
CARTPOLE = dict(env_id="CartPole-v1", hidden_sizes=[32, 32], eval_episodes=3, test_trials=1, test_episodes=3,
                checkpoint_every=0)
ISSUE_SPEC = """\
preset: default
overrides: {env_id: CartPole-v1, env_steps: 6000, eval_every: 2000, eval_episodes: 5,
            test_trials: 1, test_episodes: 5}
space:
  learning_rate: {log_uniform: [1.0e-4, 3.0e-3]}
  hidden_sizes: {choice: [[32, 32], [64, 64]]}
objective: final_eval
seeds: 1
"""


def _spec(**data: Any) -> Any:
    data.setdefault("preset", "default")
    return parse_tune_spec(data, "t")


def _trials(out: Path, name: str = "t") -> list[Any]:
    return optuna.load_study(study_name=name, storage=f"sqlite:///{out / 'study.db'}").get_trials()


def _rows(run: Path, agent: int) -> list[list[str]]:
    with (run / rundir.EPISODES).open() as handle:
        return [r[1:-1] for r in list(csv.reader(handle))[1:] if r[0] == str(agent)]


def test_an_agent_stopped_at_an_evaluation_leaves_the_others_bit_identical(tiny: Config, tmp_path: Path):
    calls: list[tuple[list[int], list[int]]] = []

    def stop_agent_1(agents: np.ndarray, env_steps: np.ndarray, means: np.ndarray) -> list[int]:
        assert agents.shape == env_steps.shape == means.shape and np.isfinite(means).all()
        calls.append((agents.tolist(), env_steps.tolist()))
        return [1] if 1 in agents else []

    tiny = tiny.replace(env_steps=2 * tiny.eval_every)
    plain = lunar_dqn.train(tiny, tmp_path / "plain", seeds=3)
    pruned = lunar_dqn.train(tiny, tmp_path / "pruned", seeds=3, on_evaluation=stop_agent_1)
    every = tiny.eval_every
    assert calls[0] == ([0, 1, 2], [every] * 3) and calls[1] == ([0, 2], [2 * every] * 2)
    assert pruned.env_steps == [tiny.env_steps, every, tiny.env_steps]
    assert pruned.tests[1] is None and plain.tests[1] is not None
    assert json.loads((tmp_path / "pruned" / rundir.TEST).read_text())["agents"][1]["stopped"] is True
    for k in (0, 2):
        assert _rows(tmp_path / "plain", k) == _rows(tmp_path / "pruned", k)
        assert torch.equal(lunar_dqn.load(tmp_path / "plain", agent=k).theta,
                           lunar_dqn.load(tmp_path / "pruned", agent=k).theta)
        assert plain.tests[k]["rewards"] == pruned.tests[k]["rewards"]
    assert _rows(tmp_path / "plain", 1) != _rows(tmp_path / "pruned", 1)


def test_the_issues_tiny_spec_runs_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    spec = tmp_path / "tiny.yaml"
    spec.write_text(ISSUE_SPEC)
    out = tmp_path / "study"
    assert main(["tune", "run", str(spec), "--out", str(out), "--trials", "2", "--workers", "1"]) == 0
    assert (out / "study.db").is_file() and (out / "best.yaml").is_file()
    trials = _trials(out, "tiny")
    assert [t.state.name for t in trials] == ["COMPLETE", "COMPLETE"]
    best = max(trials, key=lambda t: t.value)
    config = make_config(config_file=out / "best.yaml")  # what `train --config DIR/best.yaml` reads
    assert config.env_id == "CartPole-v1" and config.env_steps == 6000
    assert config.learning_rate == best.params["learning_rate"]
    assert list(config.hidden_sizes) == json.loads(best.params["hidden_sizes"])
    assert main(["tune", "report", str(out)]) == 0
    assert (out / "report.md").is_file() and (out / "report.html").is_file() and (out / "figures/history.png").is_file()
    assert "best trial" in capsys.readouterr().out
    report = (out / "report.md").read_text()
    assert (out / "figures/importances.png").is_file()  # Optuna draws it from 2 trials: it must say it ranks nothing
    assert "from 2 complete trials only: too few to rank the parameters" in report


def test_a_tiny_study_finds_a_better_learning_rate_than_the_bad_one_it_starts_from(tmp_path: Path):
    bad = 1e-6
    spec = _spec(overrides=dict(CARTPOLE, env_steps=2000, eval_every=1000, learning_starts=200, target_update=100,
                                epsilon_fraction=0.2, train_every=1, gradient_steps=1),
                 space={"learning_rate": {"uniform": [bad, 1e-2]}}, enqueue=[{"learning_rate": bad}],
                 sampler={"name": "random", "seed": 0})
    updates: list[dict[str, Any]] = []
    summary = run_study(spec, tmp_path / "lr", trials=4, population_size=4, progress=updates.append)
    trials = _trials(tmp_path / "lr")
    assert len(trials) == 4 and all(t.state.name == "COMPLETE" for t in trials)
    assert trials[0].params["learning_rate"] == bad  # the enqueued one ran first
    best = max(trials, key=lambda t: t.value)
    # the sampler is seeded, so the learning rates are the same on any CPU (1e-6, then 5.5e-3, 7.2e-3,
    # 6.0e-3); the scores are not (an AMD EPYC: 38 for 1e-6, 143-186 for the others): the margin of
    # 20 only asks that the best trial learnt something the bad one did not
    assert [round(t.params["learning_rate"], 4) for t in trials[1:]] == [0.0055, 0.0072, 0.006]
    assert best.number != 0 and best.value > trials[0].value + 20
    assert summary.best["number"] == best.number
    done = [u["done"] for u in updates]
    assert done == sorted(done) and any(0 < d < 4 for d in done) and updates[-1] == {
        "done": 4, "total": 4, "best": best.value}
    assert make_config(config_file=tmp_path / "lr/best.yaml").learning_rate == best.params["learning_rate"]
    assert len({t.user_attrs["population"] for t in trials}) == 1  # one shape: one population of 4


def test_clock_to_solve_is_the_env_steps_to_solve_times_one_agents_measured_cost(tmp_path: Path):
    """Each trial's cost of an env step is measured alone after it trains; a seed's value is its
    env steps to the first evaluation >= solved_at (or twice the budget) times that cost."""
    spec = _spec(overrides=dict(CARTPOLE, env_steps=1500, eval_every=500, learning_starts=200, target_update=100),
                 space={"num_envs": {"choice": [1, 4]}}, objective="clock_to_solve", solved_at=30,
                 enqueue=[{"num_envs": 1}, {"num_envs": 4}], sampler={"name": "random", "seed": 0})
    run_study(spec, tmp_path / "clock", trials=2, population_size=1)
    trials = _trials(tmp_path / "clock")
    assert [t.state.name for t in trials] == ["COMPLETE", "COMPLETE"]
    for t in trials:
        cost = t.user_attrs["us_per_step"]
        assert 1 < cost < 1e6
        assert t.user_attrs["seed_values"]["clock_to_solve"] == [pytest.approx(t.value)]  # one seed
        never = 2 * 1500 * CLOCK_NEVER_US / 1e6  # the same for every trial, whatever its cost
        steps = t.value / cost * 1e6  # else an evaluation's env step (every 500)
        assert t.value == pytest.approx(never) or min(abs(steps - s) for s in (500, 1000, 1500)) < 1e-6 * steps
        # a seed stopped at its solve is not tested: test_iqm is over the seeds that never solved
        solved = t.value != pytest.approx(never)
        assert t.user_attrs["tested_seeds"] == (0 if solved else 1)
        assert ("test_iqm" in t.user_attrs) == (not solved)
    from lunar_dqn.apps.tune.study import seed_value

    seed = {"evaluations": [[500, 10.0, 1.0], [1000, 40.0, 2.0]], "budget": 1500, "us_per_step": 200.0}
    assert seed_value(seed, "clock_to_solve", 30, 9.0) == pytest.approx(1000 * 200e-6)
    assert seed_value(seed, "clock_to_solve", 50, 9.0) == pytest.approx(never)  # a cheap trial that never solves
    assert seed_value(seed, "clock_to_solve", 30, 9.0, clock_limit_s=0.3) == pytest.approx(1000 * 200e-6)
    assert seed_value(seed, "clock_to_solve", 30, 9.0, clock_limit_s=0.1) == pytest.approx(never)  # solved too late


def test_clock_limit_stops_a_seed_at_the_first_evaluation_past_it_and_scores_it_never_solved(tmp_path: Path):
    """The cost is measured before the trial trains, so a seed past ``clock_limit_s`` of clock
    stops there (its budget unspent) and counts as never solved."""
    spec = _spec(overrides=dict(CARTPOLE, env_steps=1500, eval_every=500, learning_starts=200, target_update=100),
                 space={"num_envs": {"choice": [1]}}, objective="clock_to_solve", solved_at=1e9,
                 clock_limit_s=1e-6, sampler={"name": "random", "seed": 0})
    assert spec.clock_limit_s == 1e-6
    run_study(spec, tmp_path / "limit", trials=1, population_size=1)
    (trial,) = _trials(tmp_path / "limit")
    assert trial.state.name == "COMPLETE" and trial.user_attrs["env_steps"] == 500  # stopped at the first evaluation
    assert trial.value == pytest.approx(2 * 1500 * CLOCK_NEVER_US / 1e6)


@pytest.mark.parametrize(("extra", "says"), [
    ({"objective": "clock_to_solve", "clock_limit_s": -1}, "clock_limit_s=-1 is invalid: expected a positive"),
    ({"objective": "clock_to_solve", "clock_limit_s": True}, "clock_limit_s=True is invalid"),
    ({"objective": "final_eval", "clock_limit_s": 60}, "clock_limit_s needs the objective clock_to_solve"),
])
def test_a_bad_clock_limit_is_refused_in_one_line(extra: dict[str, Any], says: str):
    with pytest.raises(TuneSpecError, match=says):
        _spec(overrides=dict(CARTPOLE, env_steps=1500, eval_every=500), space={"num_envs": {"choice": [1]}}, **extra)


def test_aggregate_mean_makes_a_never_solved_seed_count_where_the_iqm_ignores_it():
    """With 5 seeds the IQM drops the worst seed, so a trial that misses one seed scores as if it
    solved them all; ``aggregate: mean`` charges the miss."""
    from lunar_dqn.apps.tune.study import trial_values

    base = dict(overrides=dict(CARTPOLE, env_steps=1500, eval_every=500), space={"num_envs": {"choice": [1]}},
                objective="steps_to_solve", solved_at=30)
    seeds = [{"evaluations": [[500 * (1 + i % 2), 40.0, 1.0]], "budget": 1500} for i in range(4)]
    seeds.append({"evaluations": [[1500, 10.0, 1.0]], "budget": 1500})  # never solved: 2 x 1500
    result = {"seeds": seeds}
    values = [500.0, 1000.0, 500.0, 1000.0, 3000.0]
    assert _spec(**base).aggregate == "iqm"
    (by_iqm,), per_seed = trial_values(result, _spec(**base), 9.0)
    assert per_seed["steps_to_solve"] == values
    # sorted 500, 500, 1000, 1000, 3000: the middle half weighs them 0, 0.75, 1, 0.75, 0
    assert by_iqm == pytest.approx((0.75 * 500 + 1000 + 0.75 * 1000) / 2.5)
    (by_mean,), _ = trial_values(result, _spec(**base, aggregate="mean"), 9.0)
    assert by_mean == pytest.approx(sum(values) / 5)
    with pytest.raises(TuneSpecError, match="aggregate='median' is invalid: expected one of iqm, mean"):
        _spec(**base, aggregate="median")


def test_trials_are_grouped_by_shape_and_a_trials_seeds_train_together(tmp_path: Path):
    shapes = [[8], [16], [8], [16]]
    base = {k: v for k, v in CARTPOLE.items() if k != "hidden_sizes"}
    spec = _spec(overrides=dict(base, env_steps=300, eval_every=300, eval_episodes=1, learning_starts=64),
                 space={"hidden_sizes": {"choice": [[8], [16]]}}, enqueue=[{"hidden_sizes": h} for h in shapes],
                 seeds=2)
    run_study(spec, tmp_path / "g", trials=4, population_size=4)
    trials = _trials(tmp_path / "g")
    assert [json.loads(t.params["hidden_sizes"]) for t in trials] == shapes
    labels = [t.user_attrs["population"] for t in trials]
    assert labels[0] == labels[2] and labels[1] == labels[3] and labels[0] != labels[1]
    assert all(t.user_attrs["seeds"] == [0, 1] and t.user_attrs["env_steps"] == 600 for t in trials)
    assert all(len(t.user_attrs["seed_values"]["final_eval"]) == 2 for t in trials)


def test_a_pruned_trial_stops_and_the_database_equals_the_reports_table(tmp_path: Path):
    # every CartPole episode lasts at least 8 steps, so upper: 0 prunes each trial at its first report
    spec = _spec(overrides=dict(CARTPOLE, env_steps=600, eval_every=200, eval_episodes=1, learning_starts=64),
                 space={"learning_rate": {"log_uniform": [1e-4, 1e-2]}, "gamma": {"uniform": [0.9, 0.99]}},
                 pruner={"name": "threshold", "upper": 0.0}, seeds=2)
    out = tmp_path / "p"
    run_study(spec, out, trials=3, population_size=3)
    trials = _trials(out)
    assert [t.state.name for t in trials] == ["PRUNED"] * 3
    assert all(t.user_attrs["pruned_at"] == 200 and t.user_attrs["env_steps"] == 2 * 200 for t in trials)
    assert all(list(t.intermediate_values) == [200] for t in trials)
    written = report(out)
    with written["trials_csv"].open() as handle:
        table = list(csv.DictReader(handle))
    assert len(table) == len(trials)
    for row, t in zip(table, trials, strict=True):
        assert int(row["number"]) == t.number and row["state"] == t.state.name
        assert float(row["learning_rate"]) == t.params["learning_rate"] and float(row["gamma"]) == t.params["gamma"]
        assert int(row["pruned_at"]) == t.user_attrs["pruned_at"] and int(row["env_steps"]) == t.user_attrs["env_steps"]
        assert row["final_eval"] == ("" if t.value is None else str(t.value))
    assert "| PRUNED |" in written["markdown"].read_text()


def test_a_retry_that_was_interrupted_is_not_retried_again(tmp_path: Path):
    study = optuna.create_study(storage=f"sqlite:///{tmp_path / 's.db'}", study_name="r")
    dist = {"x": optuna.distributions.FloatDistribution(0, 1)}
    first = study.ask(dist)  # left RUNNING, as by a killed run
    assert recover(study) == [first.number]
    retry = study.ask(dist)
    assert retry.params == first.params and retry.user_attrs["retry_of"] == first.number
    assert recover(study) == []  # the retry was interrupted too: FAIL, not enqueued again
    study.ask()  # killed while being asked: no parameters drawn, it never trained
    assert recover(study, ["x"]) == []
    states = [t.state.name for t in study.get_trials()]
    assert states == ["FAIL", "FAIL", "FAIL"] and counted(study) == 0


def _states(db: Path) -> list[str]:
    """Each trial's state, RUNNING only once its parameters are drawn (it trains)."""
    query = ("select t.state, count(p.param_id) from trials t left join trial_params p on p.trial_id = t.trial_id "
             "group by t.trial_id order by t.number")
    try:
        with sqlite3.connect(db, timeout=1) as con:
            return [state if state != "RUNNING" or n else "ASKING" for state, n in con.execute(query)]
    except sqlite3.Error:
        return []


def test_sigkill_mid_study_then_rerun_keeps_finished_trials_and_retries_running_ones_once(tmp_path: Path):
    spec = tmp_path / "k.yaml"
    spec.write_text(yaml.safe_dump({"overrides": dict(CARTPOLE, env_steps=1000, eval_every=500, eval_episodes=2,
                                                      learning_starts=64),
                                    "space": {"learning_rate": {"log_uniform": [1e-4, 1e-2]}}}))
    out = tmp_path / "k"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-m", "lunar_dqn.cli", "tune", "run", str(spec), "--out",
                             str(out), "--trials", "3", "--population-size", "1", "--workers", "1"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not {"COMPLETE", "RUNNING"} <= set(_states(out / "study.db")):  # a trial done, the next one training
        ended = proc.poll() is not None
        if ended or time.monotonic() > deadline:
            proc.kill()
            when = "before the study ended" if ended else "in 120 s"
            pytest.fail(f"no trial done with the next running {when}: {proc.communicate()[1].decode()[-2000:]}")
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = _trials(out, "k")
    done = {t.number: t.params for t in before if t.state.name == "COMPLETE"}
    running = {t.number: t.params for t in before if t.state.name == "RUNNING"}
    assert done and len(running) == 1
    summary = run_study(spec, out, trials=3, population_size=1)
    after = _trials(out, "k")
    assert summary.retried == list(running)
    assert sum(t.state.name == "COMPLETE" for t in after) == 3 == counted(optuna.load_study(
        study_name="k", storage=f"sqlite:///{out / 'study.db'}"))
    for number, params in done.items():  # finished trials kept as they were
        assert after[number].state.name == "COMPLETE" and after[number].params == params
    (killed,) = running
    assert after[killed].state.name == "FAIL" and after[killed].user_attrs["interrupted"] is True
    retries = [t for t in after if t.user_attrs.get("retry_of") == killed]
    assert len(retries) == 1 and retries[0].params == running[killed] and retries[0].state.name == "COMPLETE"


def test_a_population_killed_mid_training_resumes_from_its_checkpoint_when_retried(tmp_path: Path):
    # issue 19: the retried trials train as the population they were, from its last checkpoint
    spec = tmp_path / "r.yaml"
    spec.write_text(yaml.safe_dump({"overrides": dict(CARTPOLE, env_steps=1000, eval_every=500, eval_episodes=2,
                                                      learning_starts=64, checkpoint_every=5),
                                    "space": {"learning_rate": {"log_uniform": [1e-4, 1e-2]}},
                                    "sampler": {"name": "random", "seed": 3}, "seeds": 2}))
    out = tmp_path / "r"
    proc = subprocess.Popen([sys.executable, "-m", "lunar_dqn.cli", "tune", "run", str(spec), "--out", str(out),
                             "--trials", "2", "--population-size", "2", "--workers", "1", "--no-progress"],
                            env=dict(os.environ, OMP_NUM_THREADS="1"), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not (found := list((out / "tmp").glob(f"job-*/{rundir.CHECKPOINT}"))):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"no population checkpointed: {proc.communicate()[1].decode()[-2000:]}")
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    _, state = load_checkpoint(found[0])
    assert 0 < sum(state["env_steps"])
    summary = run_study(spec, out, trials=2, population_size=2)
    assert sorted(summary.retried) == [0, 1] and not (out / "tmp").exists()
    retries = sorted((t for t in _trials(out, "r") if t.state.name == "COMPLETE"),
                     key=lambda t: t.params["learning_rate"])
    # agents 0-1 are one trial's seeds, 2-3 the other's, in the order the trials were asked
    assert sorted(r.user_attrs["resumed_from"] for r in retries) == sorted([state["env_steps"][:2],
                                                                           state["env_steps"][2:]])
    whole = tmp_path / "whole"
    run_study(spec, whole, trials=2, population_size=2)
    uninterrupted = sorted(_trials(whole, "r"), key=lambda t: t.params["learning_rate"])
    assert [t.params for t in retries] == [t.params for t in uninterrupted]
    assert [t.user_attrs["seed_values"] for t in retries] == [t.user_attrs["seed_values"] for t in uninterrupted]
    assert [t.values for t in retries] == [t.values for t in uninterrupted]


BAD_SPECS = {
    "unknown key in the space": ({"space": {"learnin_rate": {"uniform": [0.1, 0.2]}}}, "learnin_rate"),
    "low > high": ({"space": {"gamma": {"uniform": [0.99, 0.9]}}}, "low 0.99 > high 0.9"),
    "negative learning rate": ({"space": {"learning_rate": {"uniform": [-1e-3, 1e-3]}}}, "learning_rate=-0.001"),
    "unknown objective": ({"space": {"gamma": {"uniform": [0.9, 0.99]}}, "objective": "fastest"}, "fastest"),
    "unknown distribution": ({"space": {"gamma": {"normal": [0.9, 0.01]}}}, "normal"),
}


@pytest.mark.parametrize("case", list(BAD_SPECS))
def test_bad_input_exits_2_with_one_line_and_writes_nothing(case: str, tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]):
    data, expected = BAD_SPECS[case]
    spec = tmp_path / "bad.yaml"
    spec.write_text(yaml.safe_dump({"preset": "default", **data}))
    out = tmp_path / "out"
    assert main(["tune", "run", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err and "Traceback" not in err
    assert not out.exists()


def test_a_rerun_continues_the_study_and_a_changed_spec_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                   capsys: pytest.CaptureFixture[str]):
    folder = tmp_path / "specs"
    folder.mkdir()
    (folder / "base.yaml").write_text(yaml.safe_dump(dict(CARTPOLE, env_steps=300, eval_every=300, eval_episodes=1,
                                                          learning_starts=64)))
    spec = folder / "c.yaml"
    spec.write_text(yaml.safe_dump({"config": "base.yaml", "space": {"gamma": {"uniform": [0.9, 0.99]}}}))
    out = tmp_path / "c"
    monkeypatch.chdir(folder)
    assert main(["tune", "c.yaml", "--out", str(out), "--trials", "1", "--workers", "1"]) == 0  # the old form
    assert capsys.readouterr().err.splitlines()[0] == OLD_FORM_NOTE
    monkeypatch.chdir(tmp_path)  # the config file is found from anywhere
    assert main(["tune", "run", str(spec), "--out", str(out), "--trials", "2", "--workers", "1"]) == 0
    assert [t.state.name for t in _trials(out, "c")] == ["COMPLETE", "COMPLETE"]
    report(out)  # reads the recorded spec and its config file from another folder
    capsys.readouterr()
    spec.write_text(yaml.safe_dump({"config": "base.yaml", "space": {"gamma": {"uniform": [0.9, 0.999]}}}))
    assert main(["tune", "run", str(spec), "--out", str(out), "--trials", "3", "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "another spec" in err and "(spec key space)" in err
    assert main(["tune", "run", str(spec), "--out", str(out), "--seeds", "2", "--set", "batch_size=16"]) == 2
    err = capsys.readouterr().err
    assert "--seeds 1 → 2" in err and "--set batch_size: unset → 16" in err and "spec key space" in err
    assert len(_trials(out, "c")) == 2


def test_report_numbers_read_as_numbers():
    from lunar_dqn.apps.tune.reporting import _num

    assert [_num(40_000.0), _num(200_000.0), _num(0.0004778263), _num(205.66826), _num(float("nan")),
            _num(0.00207614104200153), _num(0.98604)] == \
        ["40,000", "200,000", "4.78e-4", "205.7", "", "2.08e-3", "0.986"]


def test_the_slice_figure_keeps_its_colour_bar_off_the_panels_and_its_log_labels_apart():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    import optuna
    from optuna.visualization import matplotlib as ovm

    from lunar_dqn.apps.tune.reporting import tidy_slice

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    study.optimize(lambda t: t.suggest_float("learning_rate", 2e-4, 2e-3, log=True) * 1e5
                   + t.suggest_float("gamma", 0.98, 0.995) + t.suggest_int("target_update", 100, 2000, step=100)
                   + t.suggest_float("epsilon_fraction", 0.05, 0.3), n_trials=16)
    with matplotlib.rc_context():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            axes = ovm.plot_slice(study)
            fig = np.ravel(axes)[0].figure
            fig.set_size_inches(16, 4)
            fig.tight_layout()
            tidy_slice(axes)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    panels = list(np.ravel(axes))
    bars = [ax for ax in fig.axes if ax not in panels]
    assert len(bars) == 1 and bars[0].get_ylabel() == "Trial"
    for panel in panels:
        assert not bars[0].get_window_extent(renderer).overlaps(panel.get_window_extent(renderer)), panel.get_xlabel()
    log = next(ax for ax in panels if ax.get_xscale() == "log")
    labels = [t for t in log.get_xticklabels(which="both") if t.get_text() and t.get_visible()
              and log.get_xlim()[0] <= t.get_position()[0] <= log.get_xlim()[1]]
    assert 2 <= len(labels) <= 6, [t.get_text() for t in labels]
    boxes = sorted((t.get_window_extent(renderer) for t in labels), key=lambda b: b.x0)
    assert all(a.x1 < b.x0 for a, b in zip(boxes, boxes[1:], strict=False)), [t.get_text() for t in labels]
    assert {t.get_text() for t in labels} <= {"2e-4", "5e-4", "1e-3", "2e-3"}
    plt.close(fig)


def test_tune_run_and_report_are_shaped_like_experiment_run_and_report(capsys: pytest.CaptureFixture[str]):
    from lunar_dqn.cli import build_parser

    parser = build_parser()
    for command in (["tune", "report", "--help"], ["tune", "run", "--help"]):
        with pytest.raises(SystemExit) as stop:
            parser.parse_args(command)
        assert stop.value.code == 0
        usage = capsys.readouterr().out
        assert usage.startswith(f"usage: lunar-dqn {command[0]} {command[1]} ")
    assert "best.yaml" in main_help(parser, ["tune", "report"]) and "--trials" in main_help(parser, ["tune", "run"])
    tune_run = parser.parse_args(["tune", "run", "s.yaml", "--out", "d"])
    experiment_run = parser.parse_args(["experiment", "run", "gamma", "--out", "d"])
    assert tune_run.workers is None and experiment_run.workers is None   # one default: all cores
    from lunar_dqn.cli.options import WORKERS_HELP, all_cores_unless

    assert all_cores_unless(None) == (os.cpu_count() or 1) and all_cores_unless(1) == 1
    assert WORKERS_HELP in main_help(parser, ["experiment", "run"])
    assert "all cores" in main_help(parser, ["tune", "run"])


def main_help(parser: Any, words: list[str]) -> str:
    """The help text of the subcommand ``words``."""
    import argparse

    for word in words:
        action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = action.choices[word]
    return parser.format_help()


def test_a_study_that_fails_to_start_leaves_its_directory_as_it_was(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """Ray unreachable, say: the failure reaches the user in one line, and no tune.yaml, study.db or
    .lock is left behind to make the next try refuse or resume nothing."""
    from lunar_dqn import jobs
    from lunar_dqn.errors import LunarDQNError

    def unreachable(*_args, **_kwargs):
        raise LunarDQNError("cannot connect to Ray at nowhere")
        yield  # a generator, as a backend's run is

    monkeypatch.setattr(jobs.LocalBackend, "run", unreachable)  # as Ray fails to connect
    spec = tmp_path / "tiny.yaml"
    spec.write_text(ISSUE_SPEC)
    assert main(["tune", "run", str(spec), "--out", str(tmp_path / "new"), "--workers", "1"]) == 2
    assert not (tmp_path / "new").exists()
    (tmp_path / "empty").mkdir()
    assert main(["tune", "run", str(spec), "--out", str(tmp_path / "empty"), "--workers", "1"]) == 2
    assert list((tmp_path / "empty").iterdir()) == []
