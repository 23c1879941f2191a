"""End to end: determinism, independence from the population, exact resume, divergence."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import TINY

import lunar_dqn
from lunar_dqn.config import Config, make_config
from lunar_dqn.io import rundir


def rows(run: Path, agent: int | None = None, drop_wall: bool = True) -> list[list[str]]:
    """episodes.csv rows (optionally of one agent, with the agent column dropped), wall time dropped."""
    with (run / rundir.EPISODES).open() as handle:
        out = list(csv.reader(handle))[1:]
    if agent is not None:
        out = [r[1:] for r in out if r[0] == str(agent)]
    return [r[:-1] if drop_wall else r for r in out]


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, lunar_dqn.TrainResult]]:
    """Uninterrupted runs of the tiny config, trained once for the tests below: seed 0 alone,
    seed 1 alone, and seeds 0-2 as one population of 3."""
    tiny = make_config("default", overrides=dict(TINY))
    out = tmp_path_factory.mktemp("reference")
    runs = {"seed0": (tiny, {}), "seed1": (tiny.replace(seed=1), {}), "pop3": (tiny, {"seeds": 3, "workers": 1})}
    return {name: (out / name, lunar_dqn.train(config, out / name, **kw)) for name, (config, kw) in runs.items()}


def test_same_config_and_seed_give_the_same_run(tiny: Config, tmp_path: Path, reference):
    (first, a), (_, other) = reference["seed0"], reference["seed1"]
    b = lunar_dqn.train(tiny, tmp_path / "b")
    assert rows(first) == rows(tmp_path / "b") and len(rows(first)) > 5
    assert a.tests[0]["rewards"] == b.tests[0]["rewards"]
    assert torch.equal(lunar_dqn.load(first).theta, lunar_dqn.load(tmp_path / "b").theta)
    assert other.tests[0]["rewards"] != a.tests[0]["rewards"]


def test_an_agents_run_does_not_depend_on_its_population(reference):
    # Exact: every random draw of an agent comes from its own seed and counters, and each agent's
    # rows of the batched matmuls are computed independently, so on the CPU the episode log of
    # seed 1 alone equals seed 1's log inside a population of 3, bit for bit.
    (alone_dir, alone), (pop, together) = reference["seed1"], reference["pop3"]
    assert rows(alone_dir, agent=0) == rows(pop, agent=1)
    assert torch.equal(lunar_dqn.load(alone_dir).theta, lunar_dqn.load(pop, agent=1).theta)
    assert alone.tests[0]["rewards"] == together.tests[1]["rewards"]
    test = json.loads((pop / rundir.TEST).read_text())
    assert [a["seed"] for a in test["agents"]] == [0, 1, 2]


def test_agents_may_differ_in_numbers(tiny: Config, tmp_path: Path):
    # gradient_steps 1 vs 2: in every other learning phase only agent 1 steps (the masked path);
    # budgets differ too (agent 1 stops first, and its linear ε falls over its own budget).
    # Every agent is checked against itself alone: a number taken from any one agent shows
    first = tiny.replace(env_steps=1600)
    configs = [first, first.replace(seed=1, learning_rate=5e-4, gamma=0.9, target_update=50, epsilon_min=0.2,
                                    gradient_steps=1, train_every=2, env_steps=1200, target_tau=0.5,
                                    learning_starts=300)]
    result = lunar_dqn.train(configs, tmp_path / "mixed")
    assert len(result.tests) == 2 and result.env_steps == [1600, 1200]
    for k, config in enumerate(configs):
        lunar_dqn.train(config, tmp_path / f"alone{k}")
        assert rows(tmp_path / "mixed", agent=k) == rows(tmp_path / f"alone{k}", agent=0), k
        mixed = lunar_dqn.load(tmp_path / "mixed", agent=k).theta
        alone = lunar_dqn.load(tmp_path / f"alone{k}").theta
        assert torch.equal(mixed, alone), k  # bit for bit, not just to the logs' 6 digits


def test_an_agent_without_target_network_is_the_same_beside_one_with(tiny: Config, tmp_path: Path):
    # alone it bootstraps from its online weights directly; beside a target-network agent, from
    # a per-step copy of them: the two paths must give the same weights bit for bit
    paper_like = tiny.replace(target_update=0)
    lunar_dqn.train([paper_like, tiny.replace(seed=1)], tmp_path / "mixed")
    lunar_dqn.train(paper_like, tmp_path / "alone")
    assert rows(tmp_path / "mixed", agent=0) == rows(tmp_path / "alone", agent=0)
    assert torch.equal(lunar_dqn.load(tmp_path / "mixed", agent=0).theta, lunar_dqn.load(tmp_path / "alone").theta)


def test_sigterm_checkpoints_exits_130_and_resume_equals_an_uninterrupted_run(tiny: Config, tmp_path: Path):
    config = tiny.replace(env_steps=6000, checkpoint_every=0)  # no periodic checkpoint: SIGTERM must write one
    lunar_dqn.train(config, tmp_path / "full")
    (tmp_path / "c.yaml").write_text(json.dumps(config.to_dict()))
    run = tmp_path / "term"
    proc = subprocess.Popen([sys.executable, "-m", "lunar_dqn.cli", "train", "--config", str(tmp_path / "c.yaml"),
                             "--out", str(run), "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None and \
            len(rows(run) if (run / rundir.EPISODES).exists() else []) < 3:
        time.sleep(0.05)  # training is under way (the handler is in place once episodes are logged)
    if proc.poll() is not None or time.monotonic() >= deadline:
        proc.kill()
        pytest.fail(f"the run {'ended' if proc.poll() is not None else 'logged no 3 episodes in 120 s'} before "
                    f"SIGTERM could be sent: {proc.communicate()[1][-2000:]}")
    assert not (run / rundir.CHECKPOINT).exists()
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted: checkpoint saved" in out
    assert (run / rundir.CHECKPOINT).exists() and not (run / rundir.TEST).exists()
    assert rows(run) != rows(tmp_path / "full")  # it stopped early
    lunar_dqn.resume(run)
    assert rows(run) == rows(tmp_path / "full")
    assert torch.equal(lunar_dqn.load(run).theta, lunar_dqn.load(tmp_path / "full").theta)


def test_a_diverging_agent_is_marked_and_the_others_go_on(tiny: Config, tmp_path: Path):
    tiny = tiny.replace(loss="mse", max_grad_norm=0, target_update=0)  # the paper's learner
    configs = [tiny, tiny.replace(seed=1, learning_rate=0.1)]
    # the paper's 1e-2 already diverged; at 1e-1 the Q-values explode past divergence_loss (1e10) within 2500 steps
    result = lunar_dqn.train(configs, tmp_path / "pop")
    alone = lunar_dqn.train(tiny, tmp_path / "alone")
    assert result.diverged == [False, True]
    assert result.tests[1] is None and result.tests[0] is not None
    assert rows(tmp_path / "pop", agent=0) == rows(tmp_path / "alone", agent=0)
    test = json.loads((tmp_path / "pop" / rundir.TEST).read_text())
    assert test["agents"][1]["diverged"] is True
    assert alone.tests[0]["rewards"] == result.tests[0]["rewards"]


def test_budget_in_episodes_and_the_stop_rule(tiny: Config, tmp_path: Path):
    result = lunar_dqn.train(tiny.replace(episodes=7, env_steps=None), tmp_path / "ep", seeds=2, workers=1)
    assert result.episodes == [7, 7]
    assert [r[0] for r in rows(tmp_path / "ep", agent=1)] == [str(i) for i in range(7)]
    # the stop rule needs episodes, not learning: no gradient step within its ~10k env steps
    quiet = dict(learning_starts=10**6, eval_every=0)
    rule = tiny.replace(episodes=300, env_steps=None, stop_mean_reward=-1e9, **quiet)
    stop = lunar_dqn.train(rule, tmp_path / "stop")
    assert stop.episodes == [100]  # the 100-episode mean is first defined after 100 episodes


def test_run_directory_files(tiny: Config, reference):
    run = reference["pop3"][0]
    for name in (rundir.CONFIG, rundir.EPISODES, rundir.EVALUATIONS, rundir.TEST, rundir.MODEL, rundir.CHECKPOINT,
                 rundir.CURVE):
        assert (run / name).is_file(), name
    assert list(run.glob("events.out.tfevents.*"))
    configs = rundir.load_configs(run)
    assert [c.seed for c in configs] == [0, 1, 2] and configs[0].replace(seed=0) == tiny
    evaluations = list(csv.DictReader((run / rundir.EVALUATIONS).open()))
    assert {r["env_steps"] for r in evaluations} == {"1000", "2000"}
    assert {r["agent"] for r in evaluations} == {"0", "1", "2"}
    test = json.loads((run / rundir.TEST).read_text())
    assert len(test["agents"]) == 3 and test["agents"][0]["epsilon"] == 0.0
    policy = lunar_dqn.load(run, agent=1)
    obs = np.zeros(8, np.float32)
    assert policy(obs) in range(4) and policy.q_values(np.zeros((5, 8))).shape == (5, 4)
    again = lunar_dqn.evaluate(policy, trials=1, episodes=3)
    assert again[0]["rewards"] == test["agents"][1]["rewards"]  # same unseen seeds, same greedy policy
    with pytest.raises(lunar_dqn.LunarDQNError, match="3 agents"):
        lunar_dqn.load(run)(obs)


def test_the_papers_no_replay_variant_learns_from_the_last_32_transitions(tiny: Config, tmp_path: Path):
    # memory 32 < learning_starts 64: learning starts after 64 steps, each batch the whole memory
    config = tiny.replace(memory_size=32, batch_size=32, learning_starts=64, env_steps=600, train_every=1,
                          gradient_steps=1)
    lunar_dqn.train(config, tmp_path / "noreplay")
    from lunar_dqn.core.memory import ARRAYS, ReplayMemory
    from lunar_dqn.io.checkpoint import load_checkpoint

    tensors, state = load_checkpoint(tmp_path / "noreplay" / rundir.CHECKPOINT)
    assert state["env_steps"] == [600]
    assert state["learner"]["adam_steps"] == [600 - 64 + 1]  # one gradient step per env step from step 64
    memory = ReplayMemory(1, 32, 8)
    memory.load_state({n: tensors[f"memory_{n}"] for n in ARRAYS}, state["memory"])
    assert memory.count.tolist() == [32] and memory.obs.shape == (1, 33, 8)  # the last 32 transitions only
    for row in rows(tmp_path / "noreplay"):  # episode, env_steps at its end, reward, length, epsilon, loss
        started_learning = int(row[2]) >= 64
        assert (row[6] != "") == started_learning, row
        if started_learning:
            assert np.isfinite(float(row[6])) and float(row[6]) >= 0


def test_keep_best_off_tests_and_saves_the_last_weights(tiny: Config, tmp_path: Path):
    # keep_best on (each agent's own best evaluation) is tests/test_resume_cuts.py's
    from lunar_dqn.io.checkpoint import load_checkpoint

    last = lunar_dqn.train(tiny.replace(keep_best=False), tmp_path / "last")
    agent = json.loads((tmp_path / "last" / rundir.TEST).read_text())["agents"][0]
    assert agent["tested_weights"] == "last" and agent["tested_env_step"] == tiny.env_steps
    assert last.tests[0] is not None
    final = load_checkpoint(tmp_path / "last" / rundir.CHECKPOINT)[0]["theta"]
    assert torch.equal(lunar_dqn.load(tmp_path / "last").theta, final)


def test_train_onto_a_finished_run_is_refused_with_a_hint_that_works(reference):
    from lunar_dqn.errors import RunDirError

    run, _ = reference["seed0"]
    with pytest.raises(RunDirError, match="already holds a finished run") as caught:
        lunar_dqn.train(make_config("default", overrides=dict(TINY)), run)
    assert "lunar-dqn evaluate" in str(caught.value) and "resume" not in str(caught.value)


def test_the_last_progress_record_shows_the_epsilon_the_agents_ended_with(tiny: Config, tmp_path: Path):
    records = []
    lunar_dqn.train(tiny.replace(env_steps=600, eval_every=0, test_episodes=1), tmp_path / "run",
                    progress=records.append)
    assert records[-1].epsilon == pytest.approx(tiny.epsilon_min) and tiny.epsilon_min > 0


def test_with_averaged_evaluation_weights_the_best_weights_kept_and_tested_are_the_average(tmp_path: Path):
    from lunar_dqn.io.checkpoint import load, load_checkpoint

    # one evaluation, at the last env step: the best evaluation's weights are the weights evaluated there
    config = make_config("default", overrides={**TINY, "env_steps": 1200, "eval_every": 1200, "eval_average": 0.05,
                                               "test_episodes": 1, "compile": "off"})
    lunar_dqn.train(config, tmp_path / "run")
    tensors, _ = load_checkpoint(tmp_path / "run" / rundir.CHECKPOINT)
    assert not torch.equal(tensors["average"], tensors["theta"])
    assert torch.equal(tensors["best_theta"], tensors["average"])
    assert torch.equal(load(tmp_path / "run").theta, tensors["average"])  # the model file: what was tested
