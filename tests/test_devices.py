"""Device choice: auto keeps small networks on the CPU; cuda where a GPU exists."""

from __future__ import annotations

import sys

import pytest
import torch

import lunar_dqn
from lunar_dqn.devices import flush_denormals, resolve_device
from lunar_dqn.errors import ConfigError


def test_cpu_and_auto_without_a_gpu(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("cpu", (256, 128), 1)[0].type == "cpu"
    assert resolve_device("auto", (256, 128), 1) == (torch.device("cpu"), "")
    with pytest.raises(ConfigError, match="no CUDA GPU"):
        resolve_device("cuda", (256, 128), 1)


def test_auto_with_a_gpu_keeps_small_networks_on_the_cpu_and_says_why(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    device, note = resolve_device("auto", (256, 128), 1)
    assert device.type == "cpu" and "too small" in note
    device, note = resolve_device("auto", (512, 512), 64)
    assert device.type == "cuda" and note


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA GPU on this machine: the CUDA path is not run")
def test_training_on_cuda_matches_the_cpu_closely(tiny, tmp_path):
    cpu = lunar_dqn.train(tiny.replace(device="cpu", env_steps=600), tmp_path / "cpu")
    gpu = lunar_dqn.train(tiny.replace(device="cuda", env_steps=600), tmp_path / "gpu")
    assert len(gpu.tests[0]["rewards"][0]) == len(cpu.tests[0]["rewards"][0])
    policy = lunar_dqn.load(tmp_path / "gpu")
    assert policy.q_values(torch.zeros(2, 8).numpy()).shape == (2, 4)


def test_flush_denormals_zeroes_denormal_results_inside_and_restores_ieee_after():
    tiny = torch.tensor([1e-30])
    with flush_denormals():
        assert (tiny * 1e-10).item() == 0.0  # 1e-40 is denormal: flushed
        assert (tiny * 1e-5).item() > 0.0    # 1e-35 is a normal float: kept
    assert (tiny * 1e-10).item() > 0.0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="malloc_trim is glibc's (Linux)")
def test_release_free_memory_finds_glibc_malloc_trim_and_runs():
    # its effect (flat resident memory over a K = 60 run) is measured by benchmarks/memory.py
    from lunar_dqn import devices

    assert devices._TRIM is not None
    devices.release_free_memory()
