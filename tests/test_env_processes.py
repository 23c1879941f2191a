"""The env pool on two cores: a forked helper process steps the upper half of the slots over
shared memory. It must give the same episodes as one process (training envs, evaluations, the
test and a whole training), fail in one clear line when the helper dies, ignore Ctrl-C (the
parent stops the run) and end with its parent; the library chooses 1 or 2 processes by its
rules (affinity, load, pool size), overridable."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch
from conftest import TINY

import lunar_dqn
from lunar_dqn.core import runtime
from lunar_dqn.core.envs import EnvPool, TrainEnvs
from lunar_dqn.core.evaluate import Evaluator, run_test
from lunar_dqn.core.networks import Layout
from lunar_dqn.errors import ConfigError
from lunar_dqn.io import rundir

KWARGS = {"max_episode_steps": 60}  # short episodes: many end, so resets in both processes


def _drive(pool: EnvPool, ticks: int, seed: int) -> list[np.ndarray]:
    """Step every slot ``ticks`` times with random actions, resetting ended slots; every output."""
    rng = np.random.default_rng(seed)
    slots = np.arange(len(pool.made))
    for s in slots.tolist():
        pool.reset(s, 1000 + s)
    out = []
    for t in range(ticks):
        actions = rng.integers(0, pool.n_actions, len(slots))
        next_obs, rewards, terminated, truncated = pool.step(slots, actions)
        out += [next_obs.copy(), rewards.copy(), terminated.copy(), truncated.copy(), pool.ret.copy(),
                pool.length.copy()]
        for s in np.flatnonzero(terminated | truncated).tolist():
            pool.reset(s, 5000 + 100 * t + s)
    return out


def test_two_processes_step_the_same_episodes_as_one():
    runs = []
    for processes in (1, 2):
        pool = EnvPool("LunarLander-v3", KWARGS, 7, processes)  # odd: the halves differ in size
        assert pool.processes == processes
        try:
            runs.append(_drive(pool, 150, seed=3))
            # a single slot of either half, as a resume's replay steps it
            runs[-1].append(np.array([pool.step_one(0, 1), pool.step_one(6, 2)], dtype=float))
        finally:
            pool.close()
    assert len(runs[0]) == len(runs[1])
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a, b)


def test_training_envs_record_every_slots_actions_in_both_processes():
    envs = TrainEnvs("LunarLander-v3", KWARGS, [4, 5], num_envs=3, processes=2)
    try:
        for slot in range(6):
            envs.start(slot)
        envs.step(np.arange(6), np.array([0, 1, 2, 3, 0, 1]))
        envs.step(np.array([1, 4]), np.array([2, 3]))
        assert envs.actions == [[0], [1, 2], [2], [3], [0, 3], [1]]
        state = envs.state(np.ones(2, bool))
        obs = envs.obs.copy()
    finally:
        envs.close()
    again = TrainEnvs("LunarLander-v3", KWARGS, [4, 5], num_envs=3, processes=1)
    try:
        again.restore(state, np.ones(2, bool), np.zeros(2, np.int64))  # the replay rebuilds each env
        np.testing.assert_array_equal(again.obs, obs)
    finally:
        again.close()


def _q_fn(seed: int = 0):
    layout = Layout((8, 32, 32, 4))
    layers = layout.unpack(layout.init([seed, seed + 1]))

    def q_fn(obs: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return layout.forward(layers, obs)

    return q_fn


@pytest.mark.parametrize("epsilon", [0.0, 0.3])
def test_the_test_is_the_same_in_two_processes(epsilon):
    results = []
    for processes in (1, 2):
        evaluator = Evaluator("LunarLander-v3", KWARGS, 2, parallel=5, processes=processes)
        try:
            results.append(run_test(evaluator, _q_fn(), trials=2, episodes=6, epsilon=epsilon))
        finally:
            evaluator.close()
    assert results[0] == results[1]
    assert results[0][0]["rewards"] != results[0][1]["rewards"]  # two agents, two policies: not a trivial match


def test_a_training_is_the_same_with_its_evaluations_in_two_processes(tmp_path, monkeypatch):
    config = lunar_dqn.make_config("default", overrides={**TINY, "env_steps": 1200, "eval_every": 400,
                                                        "eval_episodes": 3, "test_episodes": 4,
                                                        "env_kwargs": {"max_episode_steps": 100}})
    out = {}
    for processes in ("1", "2"):
        monkeypatch.setenv("LUNAR_DQN_ENV_PROCESSES", processes)
        run = tmp_path / processes
        lunar_dqn.train(config, run)
        with (run / rundir.EVALUATIONS).open() as handle:
            evals = [line.split(",")[:6] for line in handle]  # without the wall-clock columns
        test = json.loads((run / rundir.TEST).read_text())["agents"][0]
        out[processes] = (evals, test["rewards"], test["mean_length"])
    assert out["1"] == out["2"]
    assert len(out["1"][0]) == 1 + 3  # the header and 3 evaluations


def test_a_dead_helper_is_one_clear_error():
    pool = EnvPool("LunarLander-v3", KWARGS, 4, processes=2)
    try:
        pool.reset(3, 1)
        pool._helper.process.kill()
        pool._helper.process.join()
        with pytest.raises(RuntimeError, match="helper process has died"):
            pool.step(np.arange(4), np.zeros(4, np.int64))
    finally:
        pool.close()


def test_the_helper_ignores_ctrl_c_and_keeps_stepping():
    pool = EnvPool("LunarLander-v3", KWARGS, 4, processes=2)
    try:
        for s in range(4):
            pool.reset(s, s)
        os.kill(pool._helper.process.pid, signal.SIGINT)
        time.sleep(0.2)
        assert pool._helper.process.is_alive()
        pool.step(np.arange(4), np.zeros(4, np.int64))
        assert pool.length.tolist() == [1, 1, 1, 1]
    finally:
        pool.close()
    assert pool._helper is None


def test_the_helper_ends_with_its_parent(tmp_path):
    script = ("import time\nfrom lunar_dqn.core.envs import EnvPool\n"
              "pool = EnvPool('LunarLander-v3', {}, 4, processes=2)\n"
              "print(pool._helper.process.pid, flush=True)\ntime.sleep(60)\n")
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        helper = int(parent.stdout.readline())
        parent.kill()
        parent.wait()
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            try:
                os.kill(helper, 0)
            except ProcessLookupError:
                break
            with open(f"/proc/{helper}/stat") as handle:  # a zombie awaiting init counts as ended
                if handle.read().split(") ")[1].startswith("Z"):
                    break
            time.sleep(0.1)
        else:
            pytest.fail("the helper outlived its parent by 10 s")
    finally:
        parent.kill()


# ---------------------------------------------------------------------------------------------
# the library's choice


@pytest.fixture
def choice(monkeypatch):
    monkeypatch.delenv("LUNAR_DQN_ENV_PROCESSES", raising=False)
    yield monkeypatch
    runtime.set_env_processes(None)


def test_two_processes_only_on_two_free_cores_and_a_large_pool(choice):
    choice.setattr(os, "sched_getaffinity", lambda _pid: {0, 1})
    choice.setattr(os, "getloadavg", lambda: (1.0, 1.0, 1.0))
    assert runtime.env_processes(64) == 2
    assert runtime.env_processes(runtime.ENV_PROCESS_MIN_SLOTS - 1) == 1  # too few slots to repay the pipe
    choice.setattr(os, "getloadavg", lambda: (1.6, 1.0, 1.0))  # the other core is busy
    assert runtime.env_processes(64) == 1
    choice.setattr(os, "getloadavg", lambda: (0.2, 1.0, 1.0))
    choice.setattr(os, "sched_getaffinity", lambda _pid: {1})  # taskset -c 1
    assert runtime.env_processes(64) == 1


def test_the_choice_is_overridable(choice):
    choice.setattr(os, "sched_getaffinity", lambda _pid: {1})
    choice.setenv("LUNAR_DQN_ENV_PROCESSES", "2")
    assert runtime.env_processes(8) == 2
    runtime.set_env_processes(1)
    assert runtime.env_processes(64) == 1
    with pytest.raises(ConfigError, match="expected 1 or 2"):
        runtime.set_env_processes(3)
    with pytest.raises(ConfigError, match="1 or 2 processes"):
        EnvPool("LunarLander-v3", {}, 2, processes=3)


def test_the_run_lock_is_free_once_released_though_a_helper_holds_its_descriptor(tmp_path):
    lock = rundir.RunLock(tmp_path)
    pool = EnvPool("LunarLander-v3", KWARGS, 4, processes=2)  # forked after the lock: it holds a copy
    try:
        lock.release()
        rundir.RunLock(tmp_path).release()  # taken again at once, the helper still alive
        assert pool._helper.process.is_alive()
    finally:
        pool.close()
