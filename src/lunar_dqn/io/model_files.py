"""Where a model lies and what its file's header says, read without torch: a run directory's
``model.safetensors``, the shipped ``"pretrained"`` lander, or a file. The command line checks a
model's path, format and agent here before torch loads, so those refusals come at once (issue
46); :func:`lunar_dqn.io.checkpoint.load_model` then checks the weights themselves."""

from __future__ import annotations

import json
import os
from importlib import resources
from pathlib import Path
from typing import Any

from lunar_dqn.errors import ModelFileError
from lunar_dqn.io import rundir

PRETRAINED = "pretrained"
MODEL_FORMAT = "lunar-dqn-model/1"
_HEADER_MAX = 100_000_000  # safetensors' own limit on a header's size


def model_path(path: str | Path) -> Path:
    """A run directory's model file, the model shipped in the package for ``"pretrained"``, or
    the path itself."""
    if not isinstance(path, str | os.PathLike):  # an open file, bytes: read by name only, never unpickled
        raise ModelFileError(f"a model is loaded from a file name, not a path-less {type(path).__name__}: "
                             "give a run directory, the path of a model.safetensors file, or \"pretrained\"")
    if str(path) == PRETRAINED:
        return Path(str(resources.files("lunar_dqn") / "pretrained" / rundir.MODEL))
    path = Path(path)
    if path.is_dir():
        if not (path / rundir.MODEL).exists():
            holder = rundir.RunLock.holder(path) if (path / rundir.CONFIG).is_file() else None
            if holder is not None:
                raise ModelFileError(rundir.still_training(path, holder))
            what = ("a run directory whose training has not finished (resume it first)"
                    if (path / rundir.CONFIG).is_file() else "a directory, not a run directory")
            raise ModelFileError(f"{path} has no {rundir.MODEL}: it is {what}; give a finished run's "
                                 "directory or a .safetensors file")
        return path / rundir.MODEL
    if not path.exists() and not path.suffix:
        raise ModelFileError(f"{path} does not exist; give a run directory (made by `lunar-dqn train`) "
                             "or a .safetensors file")
    if path.name == rundir.CONFIG and (path.parent / rundir.MODEL).is_file():
        raise ModelFileError(f"{path} is a run's config, not a model; pass the run directory {path.parent}")
    return path


def read_header(path: Path, what: str) -> dict[str, Any]:
    """The JSON header of the safetensors file ``path`` (its ``__metadata__`` and tensor entries);
    :class:`ModelFileError` where the file is missing or is no safetensors file."""
    if not path.is_file():
        raise ModelFileError(f"{what} {path} does not exist; give a run directory or a .safetensors file")
    try:
        with open(path, "rb") as handle:
            size = int.from_bytes(handle.read(8), "little")
            if not 0 < size <= _HEADER_MAX:
                raise ValueError(size)
            header = json.loads(handle.read(size))
        if not isinstance(header, dict):
            raise ValueError(header)
    except (OSError, ValueError, UnicodeDecodeError):
        raise ModelFileError(f"{what} {path} is truncated or not a safetensors file; "
                             "retrain, or point at an intact copy") from None
    return header


def check_model(path: str | Path, agent: int | None = None) -> Path:
    """The model file that ``path`` names, refused (:class:`ModelFileError`) where it is missing,
    not a lunar-dqn model, or holds no agent ``agent``: what can be told from its header."""
    file = model_path(path)
    metadata = read_header(file, "model file").get("__metadata__") or {}
    if metadata.get("format") != MODEL_FORMAT:
        raise ModelFileError(f"{file} is not a lunar-dqn model file (format {metadata.get('format')!r}, "
                             f"expected {MODEL_FORMAT!r})")
    try:
        agents = len(json.loads(metadata["meta"])["configs"])
    except (KeyError, TypeError, ValueError):
        raise ModelFileError(f"model file {file} has corrupt metadata") from None
    if agent is not None and not 0 <= agent < agents:
        raise ModelFileError(f"agent {agent} does not exist: this model holds agents 0..{agents - 1}")
    return file
