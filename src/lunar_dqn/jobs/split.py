"""A population's run cut into shares of agents and shares merged back: the one pair.

:func:`split_run` writes the run that some of a finished population's agents would have had on
their own (an experiment files each agent as a run of its own); :func:`merge_runs` is its
inverse for the files of shares trained apart (``train --workers``). Both keep an agent's rows,
weights and test exactly: an agent's run depends only on its own config and seed.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lunar_dqn.config import Config
from lunar_dqn.io import rundir

LOGS = (rundir.EPISODES, rundir.EVALUATIONS)


def split_run(source: Path, start: int, stop: int, dest: Path) -> None:
    """Write to ``dest`` the run of agents ``start..stop-1`` of the finished run ``source``, as they
    would have had it alone (agent columns from 0): config.yaml, the CSV logs, test.json, the model
    file and the learning curve."""
    from lunar_dqn.io.checkpoint import load_model, save_model
    from lunar_dqn.io.plots import learning_curve

    dest.mkdir(parents=True, exist_ok=True)
    configs = rundir.load_configs(source)
    rundir.save_configs(dest, configs[start:stop])
    for name in LOGS:
        rundir.split_csv(source / name, dest / name, start, stop)
    test = rundir.read_test(source)
    agents = [dict(entry, agent=entry["agent"] - start) for entry in test["agents"][start:stop]]
    rundir.write_json(dest / rundir.TEST, {"wall_s": test["wall_s"], "population_size": len(configs),
                                           "agents": agents})
    theta, layout, _ = load_model(source / rundir.MODEL)
    save_model(dest / rundir.MODEL, theta[start:stop].clone(), layout.sizes, configs[start:stop])
    learning_curve(dest / rundir.EPISODES, dest / rundir.CURVE)


def merge_runs(dest: Path, sources: Sequence[Path], offsets: Sequence[int], configs: Sequence[Config],
               training: bool = False) -> tuple[dict[str, int], dict[str, Any]]:
    """The inverse of :func:`split_run`: write to ``dest`` the CSV logs and the model file of the
    runs ``sources`` (agents shifted by each one's offset, rows in a one-process run's order) for
    the population ``configs``; with ``training`` (shares trained apart, ``train --workers``) also
    the checkpoint, the TensorBoard events, the videos and the learning curve, so that the merged
    run resumes and reads as one. Returns each log's length in bytes and the merged test, which the
    caller writes last (a run is complete once test.json exists)."""
    import torch

    from lunar_dqn.io.checkpoint import load_model, save_model

    envs = configs[0].num_envs
    sizes = {name: rundir.merge_csv(dest / name, [s / name for s in sources], offsets, envs) for name in LOGS}
    models = [load_model(s / rundir.MODEL) for s in sources]
    save_model(dest / rundir.MODEL, torch.cat([m[0] for m in models]), models[0][1].sizes, list(configs))
    tests = [rundir.read_test(s) for s in sources]
    agents = [dict(entry, agent=offset + entry["agent"])
              for t, offset in zip(tests, offsets, strict=True) for entry in t["agents"]]
    test = {"wall_s": max(t["wall_s"] for t in tests), "agents": agents}
    if training:
        from lunar_dqn.io.plots import learning_curve

        counts = [len(t["agents"]) for t in tests]
        _merge_checkpoints(dest, sources, counts, sizes)
        _merge_events(dest, sources, offsets, counts)
        _merge_videos(dest, sources, offsets)
        learning_curve(dest / rundir.EPISODES, dest / rundir.CURVE, test)  # test.json is not written yet
    return sizes, test


def _merge_checkpoints(dest: Path, sources: Sequence[Path], counts: Sequence[int], sizes: dict[str, int]) -> None:
    """One checkpoint of the shares' (``counts`` agents each), with the merged logs' lengths in bytes."""
    import torch

    from lunar_dqn.core.memory import widen_rings
    from lunar_dqn.io.checkpoint import load_checkpoint, save_checkpoint

    checkpoints = [load_checkpoint(d / rundir.CHECKPOINT) for d in sources]
    shares = widen_rings([c[0] for c in checkpoints], "memory_")  # side rings of differing widths
    if any("average" in share for share in shares):
        # a share none of whose agents keeps averaged weights has none; its agents evaluate θ, and
        # their rows of the whole's are never read: θ, as Learner.load_state fills them
        shares = [share if "average" in share else {**share, "average": share["theta"]} for share in shares]
    tensors = {name: torch.cat([share[name] for share in shares]) for name in shares[0]}  # every tensor is (K, ...)
    state = _merge_state([_as_current(c[1], k) for c, k in zip(checkpoints, counts, strict=True)])
    state["episodes_csv_bytes"], state["evaluations_csv_bytes"] = sizes[rundir.EPISODES], sizes[rundir.EVALUATIONS]
    save_checkpoint(dest / rundir.CHECKPOINT, tensors, state)


def _as_current(saved: dict[str, Any], k: int) -> dict[str, Any]:
    """A share's checkpoint JSON (``k`` agents) with the train state's fields as this version
    writes them: a share checkpointed by an older lunar-dqn (one finished before an upgrade, the
    others resumed after it) has a field it lacked filled, so that the shares merge."""
    from lunar_dqn.training.train_state import TrainState

    return {**saved, **TrainState.from_json(saved, k).to_json()}


def _merge_state(states: list[Any]) -> Any:
    """Per-agent lists joined in agent order, dicts merged key by key (a key that not every share
    has, e.g. one a newer version dropped, is left out), other values the shares' common value (or
    the largest, for counters such as wall_s)."""
    head = states[0]
    if isinstance(head, dict):
        return {key: _merge_state([s[key] for s in states]) for key in head if all(key in s for s in states)}
    if isinstance(head, list):
        return [v for s in states for v in s]
    return head if all(s == head for s in states) else max(states)


def _merge_events(run_dir: Path, dirs: Sequence[Path], offsets: Sequence[int], counts: Sequence[int]) -> None:
    """The shares' TensorBoard scalars under the whole population's tags (``agent<k>/...``; each
    worker's steps/s as ``worker<w>/steps_per_second``), in one events file in RUN/."""
    from tensorboard.backend.event_processing.event_accumulator import SCALARS, EventAccumulator
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(run_dir))
    try:
        for w, (where, offset) in enumerate(zip(dirs, offsets, strict=True)):
            alone = counts[w] == 1
            events = EventAccumulator(str(where), size_guidance={SCALARS: 0})  # all of them, purges applied
            events.Reload()
            for tag in events.Tags()[SCALARS]:
                group, _, name = tag.partition("/")
                if name == "steps_per_second":
                    new = f"worker{w}/{name}"
                elif alone:
                    new = f"agent{offset}/{name}"
                else:
                    new = f"agent{offset + int(group.removeprefix('agent'))}/{name}"
                for event in events.Scalars(tag):
                    writer.add_scalar(new, event.value, event.step, walltime=event.wall_time)
    finally:
        writer.close()


def _merge_videos(run_dir: Path, dirs: Sequence[Path], offsets: Sequence[int]) -> None:
    """videos/agent<k>-step<n>.mp4 of each share, renamed to the agent's index in the population."""
    for where, offset in zip(dirs, offsets, strict=True):
        for video in sorted((where / rundir.VIDEOS).glob("agent*-step*.mp4")):
            match = re.fullmatch(r"agent(\d+)(-step\d+\.mp4)", video.name)
            if match:
                (run_dir / rundir.VIDEOS).mkdir(exist_ok=True)
                os.replace(video, run_dir / rundir.VIDEOS / f"agent{offset + int(match[1])}{match[2]}")
