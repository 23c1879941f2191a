"""jobs.shares without spawning a worker: a sharded run (RUN/workers/<w>/, shards.json) whose shares
have all finished resumes straight to their merge, which is the one-process run; a shards.json
that is corrupt or does not cover config.yaml's agents is refused in one line, touching nothing.
tests/test_parallel.py runs the workers themselves (train, Ctrl-C, SIGKILL, resume)."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest
import torch
from conftest import SHARE_BOUNDS

from lunar_dqn.errors import RunDirError
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_model
from lunar_dqn.jobs import shares


def rows(path: Path, drop: int) -> list[list[str]]:
    with path.open() as handle:
        return [row[:-drop] for row in csv.reader(handle)]


def sharded(trained: dict[str, Path], run: Path, bounds: object = SHARE_BOUNDS) -> Path:
    """A sharded run as `train --workers 2` leaves it once both workers finished, before the merge."""
    run.mkdir()
    rundir.save_configs(run, rundir.load_configs(trained["whole"]))
    (run / shares.WORKERS).mkdir()
    (run / shares.SHARDS).write_text(json.dumps({"shards": bounds}))
    for w in range(len(SHARE_BOUNDS)):
        shutil.copytree(trained[f"share{w}"], run / shares.WORKERS / str(w))
    return run


def test_a_sharded_run_whose_shares_finished_resumes_to_the_one_process_run(trained_shares: dict[str, Path],
                                                                            tmp_path: Path):
    whole = trained_shares["whole"]
    run = sharded(trained_shares, tmp_path / "run")
    assert shares.is_sharded(run) and not shares.is_sharded(whole)
    seen = []
    result = shares.resume_sharded(run, seen.append)
    assert not shares.is_sharded(run) and not (run / shares.WORKERS).exists()
    for name, drop in ((rundir.EPISODES, 1), (rundir.EVALUATIONS, 2)):
        assert rows(run / name, drop) == rows(whole / name, drop), name
    test = rundir.read_test(run)
    assert test["agents"] == rundir.read_test(whole)["agents"]
    assert torch.equal(load_model(run / rundir.MODEL)[0], load_model(whole / rundir.MODEL)[0])
    assert not result.interrupted and result.run_dir == run
    assert result.env_steps == [2000, 2000, 1999] == result.resumed_from
    assert result.episodes == [a["episodes"] for a in test["agents"]]
    assert [t["mean"] for t in result.tests] == [a["mean"] for a in test["agents"]]
    # one summed progress record: both finished shares, the whole budget done
    last = seen[-1]
    assert (last.total_units, last.done_units, last.agents) == (5999, 5999, 3)
    assert (last.unit, last.phase) == ("step", "test")
    assert last.episodes == sum(result.episodes) and last.env_steps == 5999


@pytest.mark.parametrize(("text", "why"), [
    ("not json", "is corrupt; train the run again"),
    (json.dumps({"shard": [[0, 1], [1, 3]]}), "is corrupt; train the run again"),
    (json.dumps({"shards": [[0, 1], ["x", 3]]}), "is corrupt; train the run again"),
    (json.dumps({"shards": 3}), "is corrupt; train the run again"),
    (json.dumps({"shards": []}), "does not cover the 3 agents of config.yaml; train the run again"),
    (json.dumps({"shards": [[0, 1]]}), "does not cover the 3 agents of config.yaml; train the run again"),
    (json.dumps({"shards": [[1, 3]]}), "does not cover the 3 agents of config.yaml; train the run again"),
    (json.dumps({"shards": [[0, 2], [1, 3]]}), "does not cover the 3 agents of config.yaml; train the run again"),
    (json.dumps({"shards": [[0, 1], [2, 3]]}), "does not cover the 3 agents of config.yaml; train the run again"),
    (json.dumps({"shards": [[0, 1], [1, 1], [1, 3]]}), "does not cover the 3 agents of config.yaml; train the run "
                                                       "again"),
])
def test_a_shards_file_that_is_corrupt_or_misses_agents_is_refused_in_one_line(trained_shares: dict[str, Path],
                                                                              tmp_path: Path, text: str, why: str):
    run = sharded(trained_shares, tmp_path / "run")
    (run / shares.SHARDS).write_text(text)
    before = sorted(str(p.relative_to(run)) for p in run.rglob("*"))
    with pytest.raises(RunDirError) as refused:
        shares.resume_sharded(run, None)
    assert str(refused.value) == f"{run / shares.SHARDS} {why}"
    assert sorted(str(p.relative_to(run)) for p in run.rglob("*") if p.name != rundir.LOCK) == \
        [p for p in before if not p.endswith(rundir.LOCK)]
    assert not (run / rundir.TEST).exists()
