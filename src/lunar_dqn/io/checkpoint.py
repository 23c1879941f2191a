"""Model files and checkpoints in safetensors: tensors plus JSON metadata, never pickle.

* ``model.safetensors``: ``theta`` ``(K, P)`` with the layer sizes, env and every agent's
  config in its metadata; enough to act, evaluate and record.
* ``checkpoint/state.safetensors``: what resume needs (online and target weights, Adam moments,
  replay memories) with the counters, the episodes in progress and the log marks as JSON.

Both are written atomically. Loading never executes code from the file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save

from lunar_dqn.config import Config
from lunar_dqn.core.networks import Layout
from lunar_dqn.core.policy import Policy
from lunar_dqn.errors import ConfigError, ModelFileError
from lunar_dqn.io.model_files import MODEL_FORMAT, model_path
from lunar_dqn.io.rundir import write_atomic

CHECKPOINT_FORMAT = "lunar-dqn-checkpoint/1"


def _write(path: Path, tensors: dict[str, torch.Tensor], fmt: str, meta: dict[str, Any]) -> None:
    cpu = {name: t.detach().to("cpu").contiguous() for name, t in tensors.items()}
    header = {"format": fmt, "meta": json.dumps(meta)}
    write_atomic(path, save(cpu, metadata=header))


def _read(path: Path, fmt: str, what: str) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    if not isinstance(path, str | os.PathLike):  # an open file, bytes: read by name only, never unpickled
        raise ModelFileError(f"a {what} is read from a file name, not a path-less {type(path).__name__}: "
                             "give the path of a .safetensors file or a run directory")
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"{what} {path} does not exist; give a run directory or a .safetensors file")
    try:
        tensors = load_file(str(path))
        with open(path, "rb") as handle:
            size = int.from_bytes(handle.read(8), "little")
            header = json.loads(handle.read(size))
    except (SafetensorError, OSError, ValueError, UnicodeDecodeError, RuntimeError):
        raise ModelFileError(f"{what} {path} is truncated or not a safetensors file; "
                             "retrain, or point at an intact copy") from None
    metadata = header.get("__metadata__") or {}
    if metadata.get("format") != fmt:
        raise ModelFileError(f"{path} is not a lunar-dqn {what} (format {metadata.get('format')!r}, "
                             f"expected {fmt!r})")
    try:
        meta = json.loads(metadata["meta"])
    except (KeyError, ValueError):
        raise ModelFileError(f"{what} {path} has corrupt metadata") from None
    return tensors, meta


def save_model(path: Path, theta: torch.Tensor, sizes: tuple[int, ...], configs: list[Config]) -> None:
    """Write the weights ``theta`` ``(K, P)`` of K agents with what is needed to use them."""
    meta = {"sizes": list(sizes), "configs": [c.to_dict() for c in configs]}
    _write(path, {"theta": theta}, MODEL_FORMAT, meta)


def load_model(path: Path) -> tuple[torch.Tensor, Layout, list[Config]]:
    """Read a model file: ``theta`` ``(K, P)``, its layout, the agents' configs."""
    tensors, meta = _read(path, MODEL_FORMAT, "model file")
    try:
        sizes = tuple(int(s) for s in meta["sizes"])
        configs = [Config.from_saved(c) for c in meta["configs"]]
        theta = tensors["theta"]
    except (KeyError, TypeError, ValueError, ConfigError):
        raise ModelFileError(f"model file {path} has corrupt metadata") from None
    layout = Layout(sizes, layer_norm=configs[0].layer_norm, dueling=configs[0].dueling) if configs else None
    if theta.ndim != 2 or layout is None or theta.shape[1] != layout.size or theta.shape[0] != len(configs):
        raise ModelFileError(f"model file {path}: weights of shape {tuple(theta.shape)} do not fit "
                             f"layers {list(sizes)} for {len(configs)} agents")
    bad = non_finite_rows(theta)
    if bad:
        raise ModelFileError(f"model file {path} holds weights that are not finite (NaN or inf) for agent"
                             f"{'s' if len(bad) > 1 else ''} {', '.join(map(str, bad))}; it cannot act: "
                             "retrain, or point at an intact copy")
    return theta, layout, configs


def load(path: str | Path, agent: int | None = None) -> Policy:
    """Load the policy in a run directory, a ``model.safetensors`` file, or ``"pretrained"`` (the
    lander shipped in the package). Weights only: loading never executes code. ``agent`` picks
    one agent of a population."""
    policy = Policy(*load_model(model_path(path)))
    return policy if agent is None else policy.agent(agent)


def non_finite_rows(tensor: torch.Tensor) -> list[int]:
    """The agents (rows of a ``(K, ...)`` float tensor) holding a NaN or an infinity."""
    if not tensor.is_floating_point() or tensor.ndim == 0:
        return []
    finite = torch.isfinite(tensor).reshape(tensor.shape[0], -1).all(dim=1)
    return [int(k) for k in torch.nonzero(~finite).flatten()]


def save_checkpoint(path: Path, tensors: dict[str, torch.Tensor], state: dict[str, Any]) -> None:
    """Write a checkpoint: named tensors plus a JSON-serialisable ``state``."""
    _write(path, tensors, CHECKPOINT_FORMAT, state)


def load_checkpoint(path: Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """Read what :func:`save_checkpoint` wrote."""
    return _read(path, CHECKPOINT_FORMAT, "checkpoint")
