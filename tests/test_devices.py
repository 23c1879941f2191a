"""Device choice: auto keeps small networks on the CPU; cuda where a GPU exists."""

from __future__ import annotations

import csv
import sys

import numpy as np
import pytest
import torch

import lunar_dqn
from lunar_dqn.config import make_config
from lunar_dqn.core.devices import flush_denormals, resolve_device
from lunar_dqn.core.learner import Learner
from lunar_dqn.core.networks import Layout
from lunar_dqn.errors import ConfigError
from lunar_dqn.training.population import learner_spec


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
def test_learner_steps_on_cuda_match_the_cpu_in_value():
    # the same initial weights and batches on both devices: losses and weights agree to float
    # rounding (not bit for bit: the GPU's kernels sum in another order)
    config = make_config("default", overrides={"hidden_sizes": [64, 32], "batch_size": 32})
    layout = Layout((8, 64, 32, 4))
    configs = [config, config.replace(seed=1, learning_rate=3e-4)]
    cpu, gpu = Learner(layout, learner_spec(configs), "cpu"), Learner(layout, learner_spec(configs), "cuda")
    assert torch.equal(cpu.theta.detach(), gpu.theta.detach().cpu())
    g = torch.Generator().manual_seed(0)
    for step in range(30):
        batch = {"obs": torch.randn(2, 32, 8, generator=g), "next_obs": torch.randn(2, 32, 8, generator=g),
                 "action": torch.randint(0, 4, (2, 32), generator=g), "reward": torch.randn(2, 32, generator=g),
                 "done": (torch.rand(2, 32, generator=g) < 0.1).float()}
        lc = cpu.step(batch, np.ones(2, bool))
        lg = gpu.step({k: v.cuda() for k, v in batch.items()}, np.ones(2, bool))
        np.testing.assert_allclose(lg, lc, rtol=1e-4, atol=1e-6)
        if step % 10 == 9:
            cpu.sync_target(np.ones(2, bool))
            gpu.sync_target(np.ones(2, bool))
    torch.testing.assert_close(gpu.theta.detach().cpu(), cpu.theta.detach(), rtol=1e-4, atol=1e-5)
    obs = torch.randn(2, 16, 8, generator=g)
    torch.testing.assert_close(gpu.q_values(obs.cuda()).cpu(), cpu.q_values(obs), rtol=1e-4, atol=1e-5)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA GPU on this machine: the CUDA path is not run")
def test_training_on_cuda_matches_the_cpu_until_learning_begins(tiny, tmp_path):
    # before the first gradient step both act on the same initial weights and the same random
    # draws, so their episodes agree in value; after it, rounding may flip an argmax and the runs part
    cpu = lunar_dqn.train(tiny.replace(device="cpu", env_steps=600), tmp_path / "cpu")
    gpu = lunar_dqn.train(tiny.replace(device="cuda", env_steps=600), tmp_path / "gpu")

    def early(run):
        with (run / "episodes.csv").open() as handle:
            data = list(csv.DictReader(handle))
        return [(int(r["env_steps"]), float(r["reward"]), int(r["length"]), float(r["epsilon"])) for r in data
                if int(r["env_steps"]) <= tiny.learning_starts]

    assert early(tmp_path / "cpu"), "no episode ended before learning began: lower learning_starts' bar"
    on_cpu, on_gpu = early(tmp_path / "cpu"), early(tmp_path / "gpu")
    assert [r[0] for r in on_gpu] == [r[0] for r in on_cpu]  # episodes end at the same env steps
    np.testing.assert_allclose(np.array(on_gpu), np.array(on_cpu), rtol=1e-5)
    assert len(gpu.tests[0]["rewards"][0]) == len(cpu.tests[0]["rewards"][0])
    policy = lunar_dqn.load(tmp_path / "gpu")
    obs = np.random.default_rng(0).normal(size=(4, 8)).astype(np.float32)
    layers = policy.layout.unpack(policy.theta.cuda())
    on_gpu = policy.layout.forward(layers, torch.as_tensor(obs).cuda().unsqueeze(0))[0].cpu().numpy()
    np.testing.assert_allclose(policy.q_values(obs), on_gpu, rtol=1e-4, atol=1e-5)


def test_flush_denormals_zeroes_denormal_results_inside_and_restores_ieee_after():
    tiny = torch.tensor([1e-30])
    with flush_denormals():
        assert (tiny * 1e-10).item() == 0.0  # 1e-40 is denormal: flushed
        assert (tiny * 1e-5).item() > 0.0    # 1e-35 is a normal float: kept
    assert (tiny * 1e-10).item() > 0.0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="malloc_trim is glibc's (Linux)")
def test_release_free_memory_hands_freed_heap_pages_back_to_the_os():
    # 200 MB of 4 KB blocks from the C heap, all freed but the last (which pins the heap's top, so
    # free() alone returns nothing): the resident memory must drop by most of it. Its effect over a
    # K = 60 run (flat resident memory) is measured by benchmarks/memory.py.
    import ctypes
    import os

    from lunar_dqn.core import devices

    libc = ctypes.CDLL(None)
    libc.malloc.restype, libc.free.argtypes = ctypes.c_void_p, [ctypes.c_void_p]

    def resident() -> int:
        with open("/proc/self/statm") as handle:
            return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")

    blocks = [libc.malloc(4096) for _ in range(50_000)]
    for block in blocks:
        ctypes.memset(block, 1, 4096)  # touch every page: resident
    for block in blocks[:-1]:
        libc.free(block)
    freed = resident()
    devices.release_free_memory()
    assert freed - resident() > 100 * 2**20, (freed, resident())
    libc.free(blocks[-1])
