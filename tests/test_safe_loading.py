"""Safe loading tried as an attacker would (issue 30): pickle payloads whose unpickling would
create a marker file, under the names a pickle loader would take (``.pt``, ``.pth``, ``.bin``, no
extension, and ``.safetensors``), given as paths and as open file objects, to every loader: the
model (``lunar_dqn.load``, ``load_model``, a run directory, ``"pretrained"``, the CLI), the
checkpoint (``load_checkpoint``) and resume. Each must run no code (the marker never appears) and
refuse with one clear message."""

from __future__ import annotations

import io
import os
import pickle
import shutil
import signal
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch

import lunar_dqn
from lunar_dqn.errors import LunarDQNError, ModelFileError
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint, load_model

NAMES = ["model.pt", "model.pth", "pytorch_model.bin", "model", "model.safetensors"]
KINDS = ["pickle", "torch_zip", "torch_legacy"]


class MakesMarker:
    """Unpickling this creates (opens for writing) ``path``."""

    def __init__(self, path: str):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def write_payload(path: Path, kind: str, marker: Path) -> Path:
    """A file at ``path`` whose unpickling would create ``marker``: a plain pickle, or torch.save's
    zip or legacy format (what ``torch.load`` reads), with the payload where weights would be."""
    payload = {"theta": MakesMarker(str(marker)), "state_dict": MakesMarker(str(marker))}
    if kind == "pickle":
        path.write_bytes(pickle.dumps(payload))
    elif kind == "torch_zip":
        torch.save(payload, str(path))
    else:
        torch.save(payload, str(path), _use_new_zipfile_serialization=False)
    return path


@pytest.mark.parametrize("kind", KINDS)
def test_each_payload_runs_its_code_when_unpickled(tmp_path: Path, kind: str):
    """So the marker's absence below means nothing was unpickled."""
    marker = tmp_path / "marker"
    path = write_payload(tmp_path / "payload.pt", kind, marker)
    if kind == "pickle":
        pickle.loads(path.read_bytes())["theta"].close()
    else:
        torch.load(str(path), weights_only=False)["theta"].close()
    assert marker.exists()


def _refused(call, marker: Path, match: str = "not a safetensors file|not a path-less") -> str:
    with pytest.raises(LunarDQNError, match=match) as err:
        call()
    assert not marker.exists(), "loading executed code from the file"
    assert "\n" not in str(err.value)
    return str(err.value)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", NAMES)
def test_model_loaders_refuse_a_payload_under_any_name(tmp_path: Path, name: str, kind: str):
    marker = tmp_path / "MARKER"
    path = write_payload(tmp_path / name, kind, marker)
    for call in (lambda: lunar_dqn.load(path), lambda: lunar_dqn.load(str(path), agent=0),
                 lambda: load_model(path), lambda: load_checkpoint(path)):
        assert name in _refused(call, marker, "not a safetensors file")


@pytest.mark.parametrize("kind", KINDS)
def test_model_loaders_refuse_file_objects(tmp_path: Path, kind: str):
    marker = tmp_path / "MARKER"
    path = write_payload(tmp_path / "model.pt", kind, marker)
    data = path.read_bytes()
    with path.open("rb") as handle:
        for source in (handle, io.BytesIO(data)):
            for loader in (lunar_dqn.load, load_model, load_checkpoint):
                _refused(lambda: loader(source), marker, "not a path-less")  # noqa: B023 (called at once)


@pytest.mark.parametrize("kind", KINDS)
def test_a_run_directory_and_the_cli_refuse_a_payload_model(tmp_path: Path, kind: str):
    from conftest import run_cli

    marker = tmp_path / "MARKER"
    run = tmp_path / "run"
    run.mkdir()
    write_payload(run / rundir.MODEL, kind, marker)
    _refused(lambda: lunar_dqn.load(run), marker)
    for name in NAMES[:4]:
        path = write_payload(tmp_path / name, kind, marker)
        for args in (["evaluate", path, "--trials", "1", "--episodes", "1", "--no-progress"],
                     ["record", path, "--out", tmp_path / "x.gif", "--no-progress"], ["evaluate", run]):
            proc = run_cli(*args, cwd=tmp_path)
            assert proc.returncode == 2 and "not a safetensors file" in proc.stderr, proc.stderr
            assert len(proc.stderr.splitlines()) == 1 and "Traceback" not in proc.stderr
            assert not marker.exists() and not (tmp_path / "x.gif").exists()


@pytest.mark.parametrize("kind", KINDS)
def test_a_payload_in_place_of_the_pretrained_model_runs_nothing(tmp_path: Path, monkeypatch, kind: str):
    """An attacker who replaced the package's shipped lander."""
    from conftest import run_cli

    from lunar_dqn.io import model_files

    marker = tmp_path / "MARKER"
    package = tmp_path / "package"
    shutil.copytree(Path(str(model_files.resources.files("lunar_dqn") / "pretrained")), package / "pretrained")
    write_payload(package / "pretrained" / rundir.MODEL, kind, marker)
    # where "pretrained" is found (model_files.model_path), and only there
    monkeypatch.setattr(model_files, "resources", SimpleNamespace(files=lambda name: package))
    _refused(lambda: lunar_dqn.load("pretrained"), marker)
    proc = run_cli("evaluate", "--pretrained", "--trials", "1", "--episodes", "1", "--no-progress", cwd=tmp_path)
    assert proc.returncode == 2 and "not a safetensors file" in proc.stderr and not marker.exists(), proc.stderr


@pytest.fixture(scope="module")
def checkpointed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run stopped at its first progress report: a checkpoint, no test."""
    from conftest import TINY

    from lunar_dqn.config import make_config

    run = tmp_path_factory.mktemp("safe") / "run"
    assert lunar_dqn.train(make_config("default", overrides=dict(TINY)), run,
                           progress=lambda _p: os.kill(os.getpid(), signal.SIGINT)).interrupted
    return run


@pytest.mark.parametrize("kind", KINDS)
def test_resume_refuses_a_payload_checkpoint_and_the_cli_says_so_in_one_line(checkpointed: Path, tmp_path: Path,
                                                                             kind: str):
    from conftest import run_cli

    marker = tmp_path / "MARKER"
    run = tmp_path / "run"
    shutil.copytree(checkpointed, run)
    write_payload(run / rundir.CHECKPOINT, kind, marker)
    before = (run / rundir.CHECKPOINT).read_bytes()
    _refused(lambda: lunar_dqn.resume(run), marker)
    proc = run_cli("resume", run, "--no-progress", cwd=tmp_path)
    assert proc.returncode == 2 and "not a safetensors file" in proc.stderr and not marker.exists(), proc.stderr
    assert (run / rundir.CHECKPOINT).read_bytes() == before and not (run / rundir.TEST).exists()


def test_a_model_file_given_as_a_checkpoint_or_the_reverse_is_refused(checkpointed: Path):
    # a real safetensors file of the other kind: named as such, never taken as the other
    with pytest.raises(ModelFileError, match="is not a lunar-dqn model file"):
        load_model(checkpointed / rundir.CHECKPOINT)
