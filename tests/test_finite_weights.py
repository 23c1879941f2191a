"""A model or checkpoint whose weights hold NaN or an infinity, or whose tensors have the wrong
shape for its config, is refused in one line (exit 2) by every command that loads one:
``evaluate``, ``record``, ``watch``, ``resume`` and ``lunar_dqn.load`` (issue 46: NaN weights
evaluated to ``mean -137.4 ... solved: no`` with exit 0)."""

from __future__ import annotations

import json
import os
import shutil
import signal
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file, save_file

import lunar_dqn
from lunar_dqn.errors import ModelFileError, RunDirError
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_model, save_model
from lunar_dqn.io.model_files import model_path


def _spoilt_model(where: Path, value: float) -> Path:
    theta, layout, configs = load_model(model_path("pretrained"))
    theta = theta.clone()
    theta[0, 5] = value
    path = where / "model.safetensors"
    save_model(path, theta, layout.sizes, configs)
    return path


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")], ids=["nan", "inf", "-inf"])
def test_load_refuses_weights_that_are_not_finite(tmp_path: Path, value: float):
    path = _spoilt_model(tmp_path, value)
    with pytest.raises(ModelFileError, match=r"not finite \(NaN or inf\) for agent 0; it cannot act"):
        lunar_dqn.load(path)
    with pytest.raises(ModelFileError, match="not finite"):
        lunar_dqn.load(tmp_path)  # the folder holding it


def test_every_command_that_loads_a_model_refuses_nan_weights_in_one_line(tmp_path: Path,
                                                                          monkeypatch: pytest.MonkeyPatch):
    from conftest import run_cli

    from lunar_dqn.cli import commands as cli

    path = _spoilt_model(tmp_path, float("nan"))
    monkeypatch.setattr(cli, "require_display", lambda _hint: None)  # as if a display were there
    for args in (["evaluate", path, "--trials", "1", "--episodes", "1"],
                 ["record", path, "--out", tmp_path / "x.gif"],
                 ["watch", path, "--episodes", "1"]):
        proc = run_cli(*args, cwd=tmp_path)
        assert proc.returncode == 2, (args, proc.stdout, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1 and "not finite" in proc.stderr, proc.stderr
        assert "mean" not in proc.stdout
    assert not (tmp_path / "x.gif").exists()


def test_wrong_shapes_for_the_config_are_refused(tmp_path: Path):
    theta, layout, configs = load_model(model_path("pretrained"))
    path = tmp_path / "model.safetensors"
    save_model(path, theta[:, :-4], layout.sizes, configs)
    with pytest.raises(ModelFileError, match="do not fit"):
        lunar_dqn.load(path)


@pytest.fixture(scope="module")
def checkpointed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run stopped at its first progress report: a checkpoint, no test."""
    from conftest import TINY

    run = tmp_path_factory.mktemp("finite") / "run"
    config = lunar_dqn.make_config("default", overrides={**TINY, "compile": "off"})
    assert lunar_dqn.train(config, run, progress=lambda _p: os.kill(os.getpid(), signal.SIGINT)).interrupted
    return run


def _spoil_checkpoint(run: Path, name: str, change) -> None:
    path = run / rundir.CHECKPOINT
    tensors = load_file(str(path))
    with open(path, "rb") as handle:
        metadata = json.loads(handle.read(int.from_bytes(handle.read(8), "little")))["__metadata__"]
    tensors[name] = change(tensors[name].clone())
    save_file(tensors, str(path), metadata=metadata)


def _nan(t: torch.Tensor) -> torch.Tensor:
    t.view(-1)[0] = float("nan")
    return t


@pytest.mark.parametrize(("name", "change", "says"), [
    ("theta", _nan, "the checkpoint's theta holds values that are not finite (NaN or inf) for agent 0"),
    ("adam_v", _nan, "the checkpoint's adam_v holds values that are not finite"),
    ("best_theta", _nan, "the checkpoint's best_theta holds values that are not finite"),
    ("target", lambda t: t[:, :-1].contiguous(), "the checkpoint's target has shape"),
], ids=["nan-theta", "nan-adam", "nan-best", "target-shape"])
def test_resume_refuses_a_checkpoint_with_bad_weights_in_one_line(checkpointed: Path, tmp_path: Path, name: str,
                                                                   change, says: str):
    from conftest import run_cli

    run = tmp_path / "run"
    shutil.copytree(checkpointed, run)
    _spoil_checkpoint(run, name, change)
    before = {p.name: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    with pytest.raises(RunDirError, match=says.replace("(", r"\(").replace(")", r"\)")):
        lunar_dqn.resume(run)
    proc = run_cli("resume", run, "--no-progress", cwd=tmp_path)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and says in proc.stderr, proc.stderr
    assert {p.name: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before  # nothing written
