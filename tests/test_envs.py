"""core.envs part by part: making an env (and each refusal, by its line), the nearest id of an
unknown one, the wrapper chain training steps around, the pool's slots in one process and two
(the odd slots in the helper, every output the same, its failures and its end), the helper's
loop itself, and the training envs' episodes, actions and resume (old checkpoints too)."""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import signal
import threading

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.classic_control import CartPoleEnv
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, RecordEpisodeStatistics

from lunar_dqn.core.envs import (
    LIST_IDS,
    EnvInfo,
    EnvPool,
    TrainEnvs,
    _serve,
    base_and_limit,
    env_info,
    make_env,
    probe_env,
    train_episode_seed,
    unknown_env_message,
)
from lunar_dqn.errors import ConfigError

SHORT = {"max_episode_steps": 8}  # CartPole episodes that end by the time limit within a few steps


# --- making and checking --------------------------------------------------------------------------

def test_make_env_passes_the_render_mode_and_refuses_in_lines_a_user_can_act_on():
    assert make_env("CartPole-v1", render_mode="rgb_array").render_mode == "rgb_array"
    assert make_env("CartPole-v1").render_mode is None
    with pytest.raises(ConfigError) as refused:
        make_env("LunarLander-v2")
    assert str(refused.value).startswith("env_id 'LunarLander-v2' is deprecated (") and \
        str(refused.value).endswith("); use LunarLander-v3")
    with pytest.raises(ConfigError) as refused:
        make_env("NoSuchEnv-v0")
    assert str(refused.value) == unknown_env_message("NoSuchEnv-v0")
    gym.register("lunar-dqn-test/NeedsExtra-v0", entry_point="no_such_module_xyz:Env")  # an extra not installed
    with pytest.raises(ConfigError) as refused:
        make_env("lunar-dqn-test/NeedsExtra-v0")
    assert str(refused.value) == ("lunar-dqn-test/NeedsExtra-v0 needs an extra: No module named 'no_such_module_xyz'; "
                                  "pip install 'gymnasium[box2d]'")
    with pytest.raises(ConfigError) as refused:
        make_env("LunarLander-v3", {"gravity": 1.0})
    assert str(refused.value) == ("env_kwargs {'gravity': 1.0} do not fit LunarLander-v3: gravity (current value: "
                                  "1.0) must be between -12 and 0")


def test_an_unknown_id_names_the_nearest_one_ignoring_case_or_this_projects_env():
    assert unknown_env_message("lunarlander-V3") == (
        "unknown env_id 'lunarlander-V3': Gymnasium has no such environment; did you mean 'LunarLander-v3'? "
        f"list the ids with {LIST_IDS}")
    assert "did you mean 'CartPole-v1'?" in unknown_env_message("CARTPOLE-v1")
    assert unknown_env_message("Qwzx") == (
        "unknown env_id 'Qwzx': Gymnasium has no such environment; this project's env is 'LunarLander-v3'; "
        f"list the ids with {LIST_IDS}")


def test_probe_names_what_the_user_set():
    assert probe_env("CartPole-v1", {}).obs_dim == 4 and probe_env("CartPole-v1", {}).n_actions == 2
    with pytest.raises(ConfigError, match="^env_kwargs continuous: true gives LunarLander-v3 continuous actions; DQN "
                                          "needs discrete ones: drop continuous from env_kwargs$"):
        probe_env("LunarLander-v3", {"continuous": True})


def test_training_steps_the_base_env_where_gymnasium_only_added_its_own_three_wrappers():
    made = gym.make("CartPole-v1", max_episode_steps=7)
    base, limit = base_and_limit(made)
    assert base is made.unwrapped and limit == 7
    plain = OrderEnforcing(PassiveEnvChecker(CartPoleEnv()))   # no time limit
    assert base_and_limit(plain) == (plain.unwrapped, None)
    other = RecordEpisodeStatistics(gym.make("CartPole-v1"))  # any other wrapper: as made, no limit of ours
    assert base_and_limit(other) == (other, None)


def test_training_episode_seeds_are_the_agents_own_and_below_the_limit():
    seeds = [train_episode_seed(3, i) for i in range(5)]
    assert len(set(seeds)) == 5 and seeds == [train_episode_seed(3, i) for i in range(5)]
    assert seeds != [train_episode_seed(4, i) for i in range(5)]


# --- the pool ------------------------------------------------------------------------------------

def test_a_pool_runs_in_one_process_or_two_and_refuses_three():
    with pytest.raises(ConfigError, match="^an env pool runs in 1 or 2 processes, not 3$"):
        EnvPool("CartPole-v1", {}, 2, 3)
    one = EnvPool("CartPole-v1", {}, 2)
    two = EnvPool("CartPole-v1", {}, 2, 2)
    lone = EnvPool("CartPole-v1", {}, 1, 2)  # one slot: nothing for a helper to do
    try:
        assert (one.processes, two.processes, lone.processes) == (1, 2, 1)
        assert two.remote.tolist() == [False, True] and not one.remote.any()
        assert EnvPool("CartPole-v1", {}, 5, 2).remote.tolist() == [False, True, False, True, False]
        assert one.limit == 500 and (one.obs_dim, one.n_actions) == (4, 2)
    finally:
        for pool in (one, two, lone):
            pool.close()


def _drive(pool: EnvPool, ticks: int) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    slots = np.arange(len(pool.made))
    for s in slots.tolist():
        pool.reset(s, 100 + s)
    out = []
    for t in range(ticks):
        next_obs, rewards, terminated, truncated = pool.step(slots, rng.integers(0, 2, len(slots)))
        assert next_obs.dtype == np.float32 and rewards.dtype == np.float32
        assert terminated.dtype == truncated.dtype == np.bool_
        out += [next_obs.copy(), rewards.copy(), terminated.copy(), truncated.copy(), pool.ret.copy(),
                pool.length.copy()]
        for s in np.flatnonzero(terminated | truncated).tolist():
            pool.reset(s, 1000 + 10 * t + s)
    for s in slots.tolist():  # one slot at a time, both sides, as a resume's replay steps them
        reward, terminated, truncated = pool.step_one(s, 1)
        assert type(reward) is float and type(terminated) is bool and type(truncated) is bool
        out.append(np.array([reward, terminated, truncated, pool.length[s]]))
    return out


def test_two_processes_give_every_output_of_one_and_the_time_limit_truncates():
    pools = [EnvPool("CartPole-v1", SHORT, 5, processes) for processes in (1, 2)]
    try:
        one, two = (_drive(pool, 20) for pool in pools)
        for a, b in zip(one, two, strict=True):
            np.testing.assert_array_equal(a, b)
        lengths = np.stack(one[5:120:6])  # every tick's episode lengths: the limit of 8 is where they end
        assert lengths.max() == 8 and (np.stack(one[3:120:6])[lengths == 8]).all()
    finally:
        for pool in pools:
            pool.close()


def test_the_helpers_failure_and_death_are_one_line_and_close_ends_it_cleanly():
    pool = EnvPool("CartPole-v1", {}, 2, 2)
    pool.reset(0, 1)
    pool.reset(1, 2)
    with pytest.raises(RuntimeError) as failed:
        pool.step(np.array([1]), np.array([7]))  # an action CartPole does not have, in the helper
    assert str(failed.value).startswith("the env pool's helper process failed: AssertionError: 7 ")
    process = pool._helper.process
    pool.close()
    assert not process.is_alive() and process.exitcode == 0  # it quit when told, not killed
    dead = EnvPool("CartPole-v1", {}, 2, 2)
    dead._helper.process.kill()
    dead._helper.process.join()
    with pytest.raises(RuntimeError, match="^the env pool's helper process has died"):
        dead.reset(1, 3)
    dead.close()


def test_the_helpers_loop_steps_and_resets_the_wanted_slots_and_reports_errors():
    pool = EnvPool("CartPole-v1", SHORT, 3)
    ref = EnvPool("CartPole-v1", SHORT, 3)
    parent, child = mp.Pipe()
    unused, parent_end = mp.Pipe()
    shared, answers = pool._shared, []

    def ask(command: bytes) -> None:
        parent.send_bytes(command)
        answers.append(parent.recv_bytes() if parent.poll(30) else b"no answer")

    def drive() -> None:
        with contextlib.suppress(OSError):  # the loop may have ended early (then the answers tell)
            shared.want[:] = [False, True, True]
            shared.seed[:] = [0, 11, 12]
            ask(b"r")
            shared.action[:] = [0, 1, 0]
            ask(b"s")
            shared.action[1] = 9
            ask(b"s")
            parent.send_bytes(b"q")

    before = signal.getsignal(signal.SIGINT)
    driver = threading.Thread(target=drive)
    driver.start()
    try:
        _serve(pool, child, parent_end)  # in this (main) thread: it sets SIGINT to be ignored
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)
        driver.join()
    assert answers[:2] == [b"k", b"k"] and answers[2].startswith(b"eAssertionError: 9 ")
    assert parent_end.closed
    for slot, seed, action in ((1, 11, 1), (2, 12, 0)):
        ref.reset(slot, seed)
        reward, terminated, truncated = ref.step_one(slot, action)
        np.testing.assert_array_equal(pool.obs[slot], ref.obs[slot])
        assert (shared.reward[slot], shared.terminated[slot], shared.truncated[slot]) == (reward, terminated,
                                                                                           truncated)
    assert pool.length.tolist() == [0, 1, 1]
    # the parent gone (its end closed): the loop returns
    parent.close()
    _, other_end = mp.Pipe()
    try:
        _serve(pool, child, other_end)  # returns (a loop that did not would hang here)
    finally:
        signal.signal(signal.SIGINT, before)


# --- training envs ---------------------------------------------------------------------------------

def test_training_envs_number_episodes_per_agent_and_record_their_actions():
    envs = TrainEnvs("CartPole-v1", SHORT, [5, 6], num_envs=2)
    assert envs.processes == 1 and TrainEnvs("CartPole-v1", {}, [5], 1, processes=2).processes == 1
    two = TrainEnvs("CartPole-v1", {}, [5, 6], 1, processes=2)
    assert two.processes == 2
    two.close()
    for slot in range(4):
        envs.start(slot)
    envs.step(np.arange(4), np.array([0, 1, 1, 0]))
    envs.step_one(2, 1)
    state = envs.state(np.array([True, False]))
    assert state == {"env_episode": [[0, 1], [0, 1]], "env_actions": [[[0], [1]], []], "next_episode": [2, 2]}
    assert all(type(n) is int for row in state["env_episode"] for n in row)
    assert all(type(n) is int for n in state["next_episode"])
    envs.start(1)  # agent 0's next episode: its third
    assert envs.state(np.array([True, True]))["env_episode"] == [[0, 2], [0, 1]]
    assert envs.state(np.array([True, True]))["env_actions"] == [[[0], []], [[1, 1], [0]]]


def test_a_resume_rebuilds_each_episode_in_flight_and_refuses_one_that_ends_early():
    envs = TrainEnvs("CartPole-v1", SHORT, [5, 6], num_envs=2)
    for slot in range(4):
        envs.start(slot)
    for _ in range(3):
        envs.step(np.arange(4), np.array([0, 1, 1, 0]))
    saved = envs.state(np.array([True, True]))
    back = TrainEnvs("CartPole-v1", SHORT, [5, 6], num_envs=2)
    back.restore(saved, np.array([True, True]), np.array([0, 0]))
    np.testing.assert_array_equal(back.obs, envs.obs)
    assert back.state(np.array([True, True])) == saved and back.length.tolist() == [3] * 4
    # a checkpoint from before envs were an axis: one env per agent, its actions, episode = episodes done
    old = TrainEnvs("CartPole-v1", SHORT, [5, 6])
    old.restore({"actions": [[1, 0], [0]]}, np.array([True, True]), np.array([3, 5]))
    assert old.state(np.array([True, True])) == {"env_episode": [[3], [5]], "env_actions": [[[1, 0]], [[0]]],
                                                 "next_episode": [4, 6]}
    done = TrainEnvs("CartPole-v1", SHORT, [5, 6])  # agent 1 finished: not rebuilt, its count kept
    done.restore({"actions": [[1, 0], []]}, np.array([True, False]), np.array([3, 5]))
    assert done.state(np.array([True, False]))["next_episode"] == [4, 6]
    fresh = TrainEnvs("CartPole-v1", SHORT, [5, 6])
    fresh.start(0, 3, [1, 0])
    np.testing.assert_array_equal(old.obs[0], fresh.obs[0])
    with pytest.raises(RuntimeError, match="^replayed episode ended early: the environment is not deterministic$"):
        TrainEnvs("CartPole-v1", SHORT, [5]).start(0, 0, [0, 1] * 5)  # the time limit (8) ends it: truncated


def test_a_continuous_env_is_refused_with_the_fix_for_it():
    with pytest.raises(ConfigError, match=r"^LunarLanderContinuous-v3 has a Box \(continuous\) action space; DQN "
                                          "needs discrete actions: use LunarLander-v3$"):
        probe_env("LunarLanderContinuous-v3", {})
    with pytest.raises(ConfigError, match=r"^MountainCarContinuous-v0 has a Box \(continuous\) action space; DQN "
                                          "needs discrete actions: choose an env with discrete actions$"):
        EnvPool("MountainCarContinuous-v0", {}, 1)


def test_one_slot_stepped_alone_in_the_helper_ends_its_episode_as_here():
    pools = [EnvPool("CartPole-v1", {}, 2, processes) for processes in (1, 2)]
    try:
        seen = []
        for pool in pools:
            pool.reset(1, 5)
            steps = []
            while not steps or not (steps[-1][1] or steps[-1][2]):  # always left: the pole falls (terminated)
                steps.append(pool.step_one(1, 0))
            seen.append(steps)
        assert seen[0] == seen[1] and any(terminated for _, terminated, _ in seen[0])
    finally:
        for pool in pools:
            pool.close()
    pools = [EnvPool("CartPole-v1", SHORT, 2, processes) for processes in (1, 2)]
    try:  # and by the time limit (truncated): 8 steps of a pole kept up
        for pool in pools:
            pool.reset(1, 6)
        ends = [[pool.step_one(1, step % 2) for step in range(8)] for pool in pools]
        assert ends[0] == ends[1] and ends[0][-1][2] and not any(t for _, _, t in ends[0][:-1])
    finally:
        for pool in pools:
            pool.close()


class _Dies(gym.Env):
    """An env whose step with action 1 ends its process (as a crash of Box2D would)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(2, np.float32), {}

    def step(self, action):
        if action == 1:
            import os

            os._exit(3)
        return np.zeros(2, np.float32), 0.0, False, False, {}


def test_a_helper_that_dies_mid_step_is_one_line():
    gym.register("lunar-dqn-test/Dies-v0", entry_point=_Dies)
    pool = EnvPool("lunar-dqn-test/Dies-v0", {}, 2, 2)
    try:
        pool.reset(0, 1)
        pool.reset(1, 1)
        with pytest.raises(RuntimeError, match="^the env pool's helper process has died$"):
            pool.step(np.array([0, 1]), np.array([0, 1]))   # slot 1 (the helper's) dies in its step
    finally:
        pool.close()


def test_a_process_that_leaves_its_two_process_pool_open_still_exits():
    import os
    import subprocess
    import sys
    from pathlib import Path

    import lunar_dqn

    EnvPool("CartPole-v1", {}, 2, 2).close()
    code = "from lunar_dqn.core.envs import EnvPool\npool = EnvPool('CartPole-v1', {}, 2, 2)\npool.reset(1, 0)\n"
    env = {**os.environ, "PYTHONPATH": str(Path(lunar_dqn.__file__).parents[1])}  # this lunar_dqn, as imported
    done = subprocess.run([sys.executable, "-c", code], env=env, timeout=60, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


class _Spaces(gym.Env):
    """An env of the given spaces (never stepped: env_info only reads them)."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space):
        self.observation_space, self.action_space = observation_space, action_space


@pytest.mark.parametrize(("obs", "actions", "message"), [
    (gym.spaces.Box(-1, 1, (3,)), gym.spaces.MultiDiscrete([2, 2]),
     "Odd-v0 has a MultiDiscrete action space; DQN needs discrete actions: choose an env with discrete actions"),
    (gym.spaces.Box(-1, 1, (2, 2)), gym.spaces.Discrete(3),
     "Odd-v0 has observations of shape (2, 2); lunar-dqn needs a flat vector observation (a 1-D Box)"),
    (gym.spaces.Discrete(5), gym.spaces.Discrete(3),
     "Odd-v0 has observations of shape (); lunar-dqn needs a flat vector observation (a 1-D Box)"),
])
def test_an_env_dqn_cannot_drive_is_refused_by_what_it_has(obs: gym.Space, actions: gym.Space, message: str):
    with pytest.raises(ConfigError) as refused:
        env_info(_Spaces(obs, actions), "Odd-v0")
    assert str(refused.value) == message
    assert env_info(_Spaces(gym.spaces.Box(-1, 1, (3,)), gym.spaces.Discrete(4)), "Fine-v0") == EnvInfo(3, 4)
