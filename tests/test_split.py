"""jobs.split, file by file, on one small population trained three ways: whole (3 agents in one
process), and as two shares trained apart (agent 0; agents 1-2). A split of the whole is each
share as it would be alone; the shares merged (``training``: checkpoint, TensorBoard events,
videos and curve too) are the whole, agent for agent."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch
from conftest import SHARE_BOUNDS, csv_rows

from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint, load_model
from lunar_dqn.jobs.split import merge_runs, split_run

BOUNDS = SHARE_BOUNDS
WALL = {rundir.EPISODES: 1, rundir.EVALUATIONS: 2}  # trailing wall-clock columns


def test_a_split_is_each_share_as_it_would_be_alone(trained_shares: dict[str, Path], tmp_path: Path):
    whole = trained_shares["whole"]
    for w, (a, b) in enumerate(BOUNDS):
        dest, alone = tmp_path / f"cut{w}", trained_shares[f"share{w}"]
        split_run(whole, a, b, dest)
        assert rundir.load_configs(dest) == rundir.load_configs(alone) == rundir.load_configs(whole)[a:b]
        for name, drop in WALL.items():
            assert csv_rows(dest / name, drop) == csv_rows(alone / name, drop), name
            agents = [row[0] for row in csv_rows(dest / name, drop)[1:]]
            assert sorted(set(agents)) == [str(k) for k in range(b - a)], name
        test, whole_test = rundir.read_test(dest), rundir.read_test(whole)
        assert test["population_size"] == 3 and test["wall_s"] == whole_test["wall_s"]
        assert test["agents"] == [dict(entry, agent=entry["agent"] - a) for entry in whole_test["agents"][a:b]]
        assert [e["mean"] for e in test["agents"]] == [e["mean"] for e in rundir.read_test(alone)["agents"]]
        theta, layout, configs = load_model(dest / rundir.MODEL)
        assert torch.equal(theta, load_model(alone / rundir.MODEL)[0])
        assert layout.sizes == load_model(whole / rundir.MODEL)[1].sizes and configs == rundir.load_configs(alone)
        assert (dest / rundir.CURVE).stat().st_size > 0


def test_shares_trained_apart_merge_into_the_whole_run(trained_shares: dict[str, Path], tmp_path: Path):
    whole, dest = trained_shares["whole"], tmp_path / "merged"
    dest.mkdir()
    shares = [trained_shares["share0"], trained_shares["share1"]]
    for share, names in zip(shares, (["agent0-step300.mp4", "notes.mp4"], ["agent1-step600.mp4"]), strict=True):
        (share / rundir.VIDEOS).mkdir(exist_ok=True)
        for name in names:
            (share / rundir.VIDEOS / name).write_bytes(name.encode())
    configs = rundir.load_configs(whole)
    sizes, test = merge_runs(dest, shares, [a for a, _ in BOUNDS], configs, training=True)
    for name, drop in WALL.items():
        assert csv_rows(dest / name, drop) == csv_rows(whole / name, drop), name
        assert sizes[name] == (dest / name).stat().st_size
    whole_test = rundir.read_test(whole)
    assert test["agents"] == whole_test["agents"]
    assert test["wall_s"] == max(rundir.read_test(s)["wall_s"] for s in shares)
    assert not (dest / rundir.TEST).exists()  # the caller writes it, last
    theta, layout, model_configs = load_model(dest / rundir.MODEL)
    assert torch.equal(theta, load_model(whole / rundir.MODEL)[0]) and model_configs == configs
    # the checkpoint: every agent's tensors in order, the record joined, the merged logs' lengths
    tensors, state = load_checkpoint(dest / rundir.CHECKPOINT)
    whole_tensors, whole_state = load_checkpoint(whole / rundir.CHECKPOINT)
    for name in ("theta", "target", "adam_m", "adam_v", "best_theta"):
        assert torch.equal(tensors[name], whole_tensors[name]), name
    for name in ("env_steps", "episodes", "updates", "best_mean", "best_step", "recent", "learner"):
        assert state[name] == whole_state[name], name
    assert state["episodes_csv_bytes"] == sizes[rundir.EPISODES]
    assert state["evaluations_csv_bytes"] == sizes[rundir.EVALUATIONS]
    assert state["wall_s"] == max(load_checkpoint(s / rundir.CHECKPOINT)[1]["wall_s"] for s in shares)
    assert tensors["memory_obs"].shape[0] == 3 * 2  # K·E rings
    # averaged weights: share 0's agent keeps them, share 1's none do (they evaluate θ)
    assert torch.equal(tensors["average"][0], whole_tensors["average"][0])
    assert torch.equal(tensors["average"][1:], tensors["theta"][1:])
    # videos under their population index; a file not named as one stays where it was
    assert sorted(p.name for p in (dest / rundir.VIDEOS).iterdir()) == ["agent0-step300.mp4", "agent2-step600.mp4"]
    assert (dest / rundir.VIDEOS / "agent2-step600.mp4").read_bytes() == b"agent1-step600.mp4"
    assert (shares[0] / rundir.VIDEOS / "notes.mp4").exists()
    assert (dest / rundir.CURVE).read_bytes() == (whole / rundir.CURVE).read_bytes()  # drawn with the test
    # TensorBoard: each agent's scalars under its population tag, each worker's speed under its own
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (events,) = dest.glob("events.out.tfevents.*")
    merged = EventAccumulator(str(events))
    merged.Reload()
    (reference,) = whole.glob("events.out.tfevents.*")
    one = EventAccumulator(str(reference))
    one.Reload()
    tags = set(merged.Tags()["scalars"])
    assert {"worker0/steps_per_second", "worker1/steps_per_second"} <= tags
    agent_tags = {t for t in tags if t.startswith("agent")}
    assert agent_tags == {t for t in one.Tags()["scalars"] if t.startswith("agent")}
    for tag in agent_tags:
        assert [(e.step, e.value) for e in merged.Scalars(tag)] == [(e.step, e.value) for e in one.Scalars(tag)], tag
    # each scalar as its share wrote it, wall time included
    (own,) = shares[1].glob("events.out.tfevents.*")
    share = EventAccumulator(str(own))
    share.Reload()
    assert [(e.step, e.value, e.wall_time) for e in merged.Scalars("agent2/episodic_return")] == \
        [(e.step, e.value, e.wall_time) for e in share.Scalars("agent1/episodic_return")]
    assert [(e.step, e.wall_time) for e in merged.Scalars("worker1/steps_per_second")] == \
        [(e.step, e.wall_time) for e in share.Scalars("charts/steps_per_second")]


def test_a_merge_keeps_every_scalar_and_the_whole_of_a_tag_after_its_group(trained_shares: dict[str, Path],
                                                                           tmp_path: Path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from torch.utils.tensorboard import SummaryWriter

    shares = [tmp_path / "share0", tmp_path / "share1"]
    for name, copy in zip(("share0", "share1"), shares, strict=True):
        shutil.copytree(trained_shares[name], copy)
    writer = SummaryWriter(str(shares[0]))  # more scalars than TensorBoard's default reservoir keeps (10,000)
    for step in range(10_001):
        writer.add_scalar("charts/deep/name", float(step), step)
    writer.close()
    dest = tmp_path / "merged"
    dest.mkdir()
    merge_runs(dest, shares, [0, 1], rundir.load_configs(trained_shares["whole"]), training=True)
    (events,) = dest.glob("events.out.tfevents.*")
    merged = EventAccumulator(str(events), size_guidance={"scalars": 0})
    merged.Reload()
    assert [e.value for e in merged.Scalars("agent0/deep/name")] == [float(s) for s in range(10_001)]


@pytest.mark.parametrize("which", ["share0", "share1"])  # one agent that averages; two that do not
def test_one_share_merged_is_its_own_run(trained_shares: dict[str, Path], tmp_path: Path, which: str):
    share = trained_shares[which]
    dest = tmp_path / "one"
    dest.mkdir()
    sizes, test = merge_runs(dest, [share], [0], rundir.load_configs(share), training=True)
    for name in WALL:  # a merge writes "\n" line ends
        assert (dest / name).read_bytes() == (share / name).read_bytes().replace(b"\r\n", b"\n"), name
        assert sizes[name] == (dest / name).stat().st_size
    assert test["agents"] == rundir.read_test(share)["agents"]
    tensors, state = load_checkpoint(dest / rundir.CHECKPOINT)
    own_tensors, own_state = load_checkpoint(share / rundir.CHECKPOINT)
    assert sorted(tensors) == sorted(own_tensors)
    for name, value in own_tensors.items():
        assert torch.equal(tensors[name], value), name
    assert {k: v for k, v in state.items() if not k.endswith("_bytes")} == \
        {k: v for k, v in own_state.items() if not k.endswith("_bytes")}


def test_a_split_makes_its_folder_or_writes_into_one_that_exists(trained_shares: dict[str, Path], tmp_path: Path):
    nested = tmp_path / "not" / "yet" / "there"
    split_run(trained_shares["whole"], 1, 2, nested)
    existing = tmp_path / "here"
    existing.mkdir()
    split_run(trained_shares["whole"], 1, 2, existing)
    for dest in (nested, existing):
        assert [c.seed for c in rundir.load_configs(dest)] == [1]


def test_a_merge_without_training_writes_only_the_logs_and_model(trained_shares: dict[str, Path], tmp_path: Path):
    dest = tmp_path / "plain"
    dest.mkdir()
    shares = [trained_shares["share0"], trained_shares["share1"]]
    sizes, test = merge_runs(dest, shares, [0, 1], rundir.load_configs(trained_shares["whole"]))
    assert sorted(p.name for p in dest.iterdir()) == sorted([rundir.EPISODES, rundir.EVALUATIONS, rundir.MODEL])
    assert json.dumps(test["agents"]) == json.dumps(rundir.read_test(trained_shares["whole"])["agents"])
