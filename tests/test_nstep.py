"""n-step returns against a hand computation: the memory stores each env step once and builds
the windows at sample time (returns, horizons, done flags, bootstrap observations), and the
guarantees (exact resume mid-episode, one agent alone = in a population) with n_step > 1."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import stop_at_evaluation

import lunar_dqn
from lunar_dqn.config import Config
from lunar_dqn.core.learner import done_flags, td_targets
from lunar_dqn.core.memory import ARRAYS, ReplayMemory


def test_n_step_target_discounts_the_bootstrap_by_gamma_to_the_horizon():
    reward, done, gamma = torch.tensor([[5.0, 1.0, 2.0]]), torch.tensor([[0.0, 0.0, 1.0]]), torch.tensor([[0.9]])
    next_q = torch.tensor([[[1.0, 4.0], [2.0, 0.0], [3.0, 3.0]]])
    horizon = torch.tensor([[3.0, 1.0, 2.0]])
    y = td_targets(reward, done, gamma, next_q, horizon=horizon)
    torch.testing.assert_close(y, torch.tensor([[5.0 + 0.9 ** 3 * 4.0, 1.0 + 0.9 * 2.0, 2.0]]))


def _play(mem: ReplayMemory, steps: list[tuple[float, float, float, str]], truncation: str = "bootstrap") -> None:
    """Store one agent's steps ``(obs, reward, next_obs, end)``, end "" / "terminated" /
    "truncated"; each observation is a constant vector, the action ``int(obs) % 4``."""
    for obs, reward, next_obs, end in steps:
        terminated, truncated = np.array([end == "terminated"]), np.array([end == "truncated"])
        mem.add(np.array([0]), np.full((1, 2), obs, np.float32), np.array([int(obs) % 4]),
                np.array([reward], np.float32), np.full((1, 2), next_obs, np.float32),
                done_flags(terminated, truncated, truncation), terminated | truncated)


def _all(mem: ReplayMemory) -> dict[str, list[float]]:
    """Every held transition (slots 0..count-1) of agent 0, first obs component only."""
    batch = mem.gather(np.arange(int(mem.count[0]))[None])
    return {name: (value[0, :, 0] if value.ndim == 3 else value[0]).tolist() for name, value in batch.items()}


# s_t = t; rewards 1, 2, 4, 8, 16; the 5th step ends the episode (final obs 5), the next one
# starts from s = 100 and has taken 2 steps (not yet transitions: their windows are open)
EPISODE = [(0, 1, 1, ""), (1, 2, 2, ""), (2, 4, 3, ""), (3, 8, 4, ""), (4, 16, 5, "END"),
           (100, 32, 101, ""), (101, 64, 102, "")]


@pytest.mark.parametrize("end,truncation,done", [("terminated", "bootstrap", 1.0), ("truncated", "bootstrap", 0.0),
                                                 ("truncated", "terminal", 1.0)])
def test_windows_sum_n_discounted_rewards_and_stop_at_the_episode_end(end: str, truncation: str, done: float):
    mem = ReplayMemory(1, capacity=10, obs_dim=2, n_step=3, gammas=[0.5])
    _play(mem, [(o, r, x, end if e else "") for o, r, x, e in EPISODE], truncation)
    assert mem.count.tolist() == [5]  # not yet full; the running episode's 2 steps are not held yet
    got = _all(mem)
    # by hand, γ = 0.5: from s_0: 1 + 0.5·2 + 0.25·4 = 3 (3 steps, then s_3); s_1: 2 + 2 + 2 = 6 (to s_4);
    # up to the end, s_2: 4 + 4 + 4 = 12 to the final s_5, s_3: 8 + 8 = 16 (2 steps), s_4: 16 (1 step)
    assert got["reward"] == [3.0, 6.0, 12.0, 16.0, 16.0]
    assert got["horizon"] == [3.0, 3.0, 3.0, 2.0, 1.0]
    assert got["obs"] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert got["next_obs"] == [3.0, 4.0, 5.0, 5.0, 5.0]  # the final obs, not the next episode's first
    assert got["done"] == [0.0, 0.0, done, done, done]
    assert got["action"] == [0, 1, 2, 3, 0]
    _play(mem, [(102, 128, 103, "")], truncation)  # the next episode's first window closes
    assert mem.count.tolist() == [6]
    last = mem.gather(np.array([[5]]))
    assert last["reward"].item() == 32 + 0.5 * 64 + 0.25 * 128 and last["next_obs"][0, 0, 0].item() == 103.0
    assert last["obs"][0, 0, 0].item() == 100.0 and last["horizon"].item() == 3.0 and last["done"].item() == 0.0


def test_the_ring_wraps_around_and_keeps_the_newest_windows():
    mem = ReplayMemory(1, capacity=4, obs_dim=2, n_step=2, gammas=[0.5])
    _play(mem, [(t, t + 1, t + 1, "") for t in range(9)])  # s_t = t, r_t = t + 1, no end
    # 8 windows are complete (transitions 0..7), the ring holds 4: slot u = the newest t ≡ u (mod 4)
    assert mem.count.tolist() == [4] and mem.completed.tolist() == [8]
    got = _all(mem)
    assert got["obs"] == [4.0, 5.0, 6.0, 7.0]
    assert got["reward"] == [5 + 0.5 * 6, 6 + 0.5 * 7, 7 + 0.5 * 8, 8 + 0.5 * 9]
    assert got["next_obs"] == [6.0, 7.0, 8.0, 9.0]  # s_9 is in row 9 mod 6, over transition 3's


def test_one_step_memory_bootstraps_from_the_next_row_or_the_final_obs():
    mem = ReplayMemory(1, capacity=3, obs_dim=2)
    _play(mem, [(0, 1, 1, ""), (1, 2, 2, "terminated"), (10, 3, 11, ""), (11, 4, 12, "")])
    assert mem.count.tolist() == [3] and "horizon" not in mem.gather(np.array([[0]]))
    got = _all(mem)  # slot 0: transition 3, slot 1: transition 1, slot 2: transition 2
    assert got["reward"] == [4.0, 2.0, 3.0]
    assert got["next_obs"] == [12.0, 2.0, 11.0]
    assert got["done"] == [0.0, 1.0, 0.0]


def test_no_replay_trains_on_exactly_the_last_windows_each_once():
    mem = ReplayMemory(1, capacity=4, obs_dim=2, n_step=2, gammas=[1.0], seeds=[0], batch_size=4)
    _play(mem, [(t, t, t + 1, "") for t in range(7)])  # windows of transitions 0..5 are complete
    for counter in range(3):
        sample = mem.sample(np.array([[counter]]))
        assert sample.indices.tolist() == [[[0, 1, 2, 3]]]
        assert sorted(sample.batch["obs"][0, 0, :, 0].tolist()) == [2.0, 3.0, 4.0, 5.0]


def test_the_side_ring_of_final_observations_grows_when_episodes_are_short():
    mem = ReplayMemory(1, capacity=40, obs_dim=2, n_step=2, gammas=[0.5])
    steps = []
    for episode in range(30):  # episodes of 2 steps: 30 ends within the 42 rows
        base = 10 * episode
        steps += [(base, 1, base + 1, ""), (base + 1, 2, base + 5, "truncated")]
    _play(mem, steps)
    assert mem.final_obs.shape[1] >= 21
    got = _all(mem)
    # slot u holds transition 20 + (u - 20) mod 40; every second one is a truncation to base + 5
    for u in range(40):
        t = 20 + (u - 20) % 40
        base = 10 * (t // 2)
        assert got["next_obs"][u] == base + 5 and got["reward"][u] == (2.0 if t % 2 else 1 + 0.5 * 2)


def test_memories_with_side_rings_of_different_widths_join_into_one(tmp_path: Path):
    """A parallel run's shares grow their side rings apart; joined, each agent samples as before."""
    from lunar_dqn.core.memory import widen_rings

    short, long = (ReplayMemory(1, capacity=40, obs_dim=2, n_step=2, gammas=[0.5]) for _ in range(2))
    _play(short, [step for e in range(30)
                  for step in ((10 * e, 1, 10 * e + 1, ""), (10 * e + 1, 2, 10 * e + 5, "truncated"))])
    _play(long, [(t, t, t + 1, "truncated" if t % 50 == 49 else "") for t in range(120)])
    assert short.final_obs.shape[1] > long.final_obs.shape[1]
    parts = widen_rings([{f"memory_{n}": t for n, t in m.state()[0].items()} for m in (short, long)], "memory_")
    plain = widen_rings([m.state()[0] for m in (short, long)])  # names without a prefix: the same padding
    assert all(torch.equal(p[n], q[f"memory_{n}"]) for p, q in zip(plain, parts, strict=True) for n in ARRAYS)
    joined = ReplayMemory(2, capacity=40, obs_dim=2, n_step=2, gammas=[0.5, 0.5])
    counters = {n: [c[n][0] for c in (short.state()[1], long.state()[1])] for n in ("steps", "ep_start", "next_slot")}
    joined.load_state({n: torch.cat([p[f"memory_{n}"] for p in parts]) for n in ARRAYS}, {"format": 2, **counters})
    idx = np.arange(40)[None].repeat(2, axis=0)
    both = joined.gather(idx)
    for k, alone in enumerate((short, long)):
        for name, value in alone.gather(idx[:1]).items():
            assert torch.equal(both[name][k], value[0]), name
    _play(long, [(200, 1, 201, "terminated")])  # and it goes on storing as the share would
    joined.add(np.array([1]), np.full((1, 2), 200, np.float32), np.array([0]), np.array([1], np.float32),
               np.full((1, 2), 201, np.float32), np.array([True]), np.array([True]))
    assert torch.equal(joined.gather(idx)["next_obs"][1], long.gather(idx[:1])["next_obs"][0])


def test_resume_mid_episode_with_open_windows_is_exact(tiny: Config, tmp_path: Path):
    """Cut one step into an episode (its n-step window open) at a step whose next one learns
    (train_every 4), past learning_starts: the resumed run equals the uncut one. The cut is the
    first periodic evaluation, placed there by eval_every (evaluations leave training as it is)."""
    config = tiny.replace(n_step=3, env_kwargs={"max_episode_steps": 90})  # truncations too
    probe = lunar_dqn.train(config, tmp_path / "probe", workers=1, progress=None).run_dir
    ends = [int(line.split(",")[2]) for line in (probe / "episodes.csv").read_text().splitlines()[1:]]
    # an episode that ends at step e, with e + 1 = 3 (mod 4) and another episode after it
    cut_at = next(e + 1 for e, after in zip(ends, ends[1:], strict=False) if e > 900 and e % 4 == 2 and after > e + 1)
    config = config.replace(eval_every=cut_at)
    lunar_dqn.train(config, tmp_path / "full", workers=1, progress=None)
    cut = lunar_dqn.train(config, tmp_path / "cut", workers=1, progress=None, on_evaluation=stop_at_evaluation(1))
    assert cut.interrupted and cut.env_steps[0] == cut_at
    lunar_dqn.resume(tmp_path / "cut", progress=None)
    rows = lambda run: [line.rsplit(",", 1)[0] for line in (run / "episodes.csv").read_text().splitlines()]  # noqa: E731
    assert rows(tmp_path / "cut") == rows(tmp_path / "full") == rows(probe)
    assert torch.equal(lunar_dqn.load(tmp_path / "cut").theta, lunar_dqn.load(tmp_path / "full").theta)


def test_n_step_training_resumes_exactly_and_does_not_depend_on_the_population(tiny: Config, tmp_path: Path):
    config = tiny.replace(n_step=3)
    lunar_dqn.train(config, tmp_path / "full", seeds=2, workers=1)
    lunar_dqn.train(config.replace(seed=1), tmp_path / "alone")
    assert torch.equal(lunar_dqn.load(tmp_path / "alone").theta, lunar_dqn.load(tmp_path / "full", agent=1).theta)
    one_step = lunar_dqn.train(tiny.replace(n_step=1), tmp_path / "one-step", seeds=2, workers=1)
    assert not torch.equal(lunar_dqn.load(tmp_path / "full").theta, lunar_dqn.load(one_step.run_dir).theta)
    # cut at the second evaluation (env step 2,000 of 2,500): a known step, not a progress report's time
    cut = lunar_dqn.train(config, tmp_path / "cut", seeds=2, workers=1, on_evaluation=stop_at_evaluation(2))
    assert cut.interrupted
    lunar_dqn.resume(tmp_path / "cut")
    assert torch.equal(lunar_dqn.load(tmp_path / "cut").theta, lunar_dqn.load(tmp_path / "full").theta)


def test_a_checkpoint_of_memory_format_1_is_refused_with_one_clear_line(tiny: Config, tmp_path: Path):
    """Format 1 stored whole n-step transitions (next_obs, horizon) and pos/count counters: the
    resume says so and what to do, and changes nothing."""
    from lunar_dqn.errors import RunDirError
    from lunar_dqn.io import rundir
    from lunar_dqn.io.checkpoint import load_checkpoint, save_checkpoint

    run = tmp_path / "old"
    assert lunar_dqn.train(tiny, run, workers=1, on_evaluation=stop_at_evaluation(1)).interrupted
    tensors, state = load_checkpoint(run / rundir.CHECKPOINT)
    k, n, d = tensors["memory_obs"].shape
    old = {name: t for name, t in tensors.items() if not name.startswith("memory_")}
    old.update(memory_obs=torch.zeros(k, n, d), memory_next_obs=torch.zeros(k, n, d),
               memory_action=torch.zeros(k, n, dtype=torch.int64), memory_reward=torch.zeros(k, n),
               memory_done=torch.zeros(k, n))
    state["memory"] = {"pos": [5], "count": [5]}
    save_checkpoint(run / rundir.CHECKPOINT, old, state)
    before = (run / rundir.CHECKPOINT).read_bytes()
    with pytest.raises(RunDirError, match=r"replay memory of format 1 .* cannot resume; train it again") as err:
        lunar_dqn.resume(run)
    assert "\n" not in str(err.value) and (run / rundir.CHECKPOINT).read_bytes() == before


def test_a_side_ring_doubles_only_while_its_next_slot_holds_an_end_inside_the_rows():
    """Every step a truncation (n = 2: R = capacity + 2 rows): the ends inside the rows are the
    last R, so the ring is the smallest 16 · 2^m slots >= R (R = 32, 64, 65: 32, 64, 128), and
    every held transition still bootstraps from its own final observation; ends every 10 steps
    need 5 of 42 rows' worth: the first 16 slots."""
    for capacity, width in ((30, 32), (62, 64), (63, 128)):
        mem = ReplayMemory(1, capacity=capacity, obs_dim=2, n_step=2, gammas=[0.5])
        _play(mem, [(t, 1.0, t + 1, "truncated") for t in range(400)])
        assert mem.final_obs.shape[1] == width, capacity
        got = _all(mem)
        assert [n - o for o, n in zip(got["obs"], got["next_obs"], strict=True)] == [1.0] * capacity
    sparse = ReplayMemory(1, capacity=40, obs_dim=2, n_step=2, gammas=[0.5])
    _play(sparse, [(t, 1.0, t + 1, "truncated" if t % 10 == 9 else "") for t in range(400)])
    assert sparse.final_obs.shape[1] == 16
