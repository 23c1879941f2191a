"""Choosing the device: the CPU wins for small MLPs, whose cost is dispatch, not arithmetic."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from lunar_dqn.errors import ConfigError

# Below this many hidden units × agents, a GPU only adds launch and transfer latency to each of
# the thousands of tiny steps per second (see docs/benchmarks.md).
GPU_WORTH_IT = 64 * 512


def resolve_device(requested: str, hidden_sizes: Sequence[int], num_agents: int) -> tuple[torch.device, str]:
    """The device to train on, and a one-line note saying why when ``auto`` chose it."""
    if requested == "cpu":
        return torch.device("cpu"), ""
    if requested == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError("device=cuda but PyTorch sees no CUDA GPU; use --device cpu or auto")
        return torch.device("cuda"), ""
    width = sum(hidden_sizes) * num_agents
    if not torch.cuda.is_available():
        return torch.device("cpu"), ""
    if width < GPU_WORTH_IT:
        return torch.device("cpu"), (f"device auto: using the CPU; a GPU is present but {num_agents} agent(s) "
                                     f"of {list(hidden_sizes)} are too small to gain from it "
                                     "(--device cuda to force it)")
    return torch.device("cuda"), f"device auto: using the GPU for {num_agents} agents of {list(hidden_sizes)}"
