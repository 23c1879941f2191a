"""The library's run-time settings: threads, and the compiled gradient step (compile: auto|on|off)
with the guarantees the eager step has: same seed, same run; exact resume; an agent's weights
bit-identical alone or in any population."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import stop_at_evaluation

import lunar_dqn
from lunar_dqn.config import Config
from lunar_dqn.core import runtime
from lunar_dqn.core.learner import Learner, gradient_steps
from lunar_dqn.core.networks import Layout
from lunar_dqn.errors import ConfigError
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import load_checkpoint
from lunar_dqn.training import compiling
from lunar_dqn.training.population import compile_spec, learner_spec
from lunar_dqn.training.trainer import Trainer

LAYOUT = Layout((8, 32, 32, 4))  # the tiny fixture's network: one compiled graph per K for the whole file


def _batches(k: int, steps: int, b: int = 32) -> list[dict[str, torch.Tensor]]:
    g = torch.Generator().manual_seed(7)
    return [{"obs": torch.randn(k, b, 8, generator=g), "next_obs": torch.randn(k, b, 8, generator=g),
             "action": torch.randint(0, 4, (k, b), generator=g), "reward": 10 * torch.randn(k, b, generator=g),
             "done": (torch.rand(k, b, generator=g) < 0.2).float()} for _ in range(steps)]


def _train(learner: Learner, batches: list[dict[str, torch.Tensor]], agents: slice) -> None:
    for batch in batches:
        learner.step({name: value[agents] for name, value in batch.items()}, np.ones(learner.theta.shape[0], bool))


def _population(tiny: Config) -> list[Config]:
    return [tiny.replace(seed=0, learning_rate=3e-3, max_grad_norm=1.0),
            tiny.replace(seed=1, learning_rate=1e-3, gamma=0.9, target_update=0, adam_betas=[0.8, 0.99])]


def test_the_library_chooses_one_thread_and_can_be_told_otherwise(tiny: Config, tmp_path: Path, monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    torch.set_num_threads(2)
    try:
        lunar_dqn.train(tiny.replace(env_steps=300, test_episodes=1), tmp_path / "a")
        assert torch.get_num_threads() == 1  # the API, not only the CLI, runs on one thread
        runtime.set_threads(2)
        assert runtime.threads() == 2 and torch.get_num_threads() == 2
        runtime.set_threads(None)
        monkeypatch.setenv("OMP_NUM_THREADS", "3")
        assert runtime.threads() == 3
        with pytest.raises(ConfigError, match="threads=0"):
            runtime.set_threads(0)
    finally:
        runtime.set_threads(None)
        torch.set_num_threads(1)


def test_compile_auto_compiles_only_where_the_budget_repays_it(tiny: Config, monkeypatch):
    assert compiling.resolve_compile(compile_spec([tiny]), torch.device("cpu")) == (False, "")  # 2,500 steps: eager
    long = tiny.replace(env_steps=500_000)
    assert compiling.resolve_compile(compile_spec([long.replace(compile="off")]), torch.device("cpu")) == (False, "")
    monkeypatch.setattr(compiling, "compile_works", lambda device="cpu": "")
    assert compiling.resolve_compile(compile_spec([long]), torch.device("cpu")) == (True, "")
    monkeypatch.setattr(compiling, "compile_works", lambda device="cpu": "torch.compile needs a C++ compiler")
    compiled, note = compiling.resolve_compile(compile_spec([long]), torch.device("cpu"))
    assert not compiled and note == "compile auto: running eager, since torch.compile needs a C++ compiler"
    with pytest.raises(ConfigError, match="compile=on but torch.compile needs a C\\+\\+ compiler"):
        compiling.resolve_compile(compile_spec([long.replace(compile="on")]), torch.device("cpu"))
    with pytest.raises(ConfigError, match="compile='fast' is invalid"):
        tiny.replace(compile="fast")


def test_a_failing_build_falls_back_to_eager_with_a_note(tiny: Config, tmp_path: Path, monkeypatch):
    def broken(*args):
        raise RuntimeError("CppCompileError: g++ exploded\nmore lines")

    monkeypatch.setattr(compiling, "compile_works", lambda device="cpu": "")
    monkeypatch.setattr(compiling, "step_function", lambda compiled: broken if compiled else gradient_steps)
    config = tiny.replace(env_steps=400_000)
    trainer = Trainer([config], tmp_path / "run", fresh=True)
    assert not trainer.compiled and trainer.learner.step_fn is gradient_steps
    assert trainer.compile_note == ("compile auto: running eager, since torch.compile failed "
                                    "(CppCompileError: g++ exploded)")
    with pytest.raises(ConfigError, match="compile=on but torch.compile failed"):
        Trainer([config.replace(compile="on")], tmp_path / "other", fresh=True)


def test_the_compiled_step_computes_what_the_eager_step_does(tiny: Config):
    configs = _population(tiny)
    eager = Learner(LAYOUT, learner_spec(configs))
    compiled = Learner(LAYOUT, learner_spec(configs), step_fn=compiling.step_function(True))
    batches = _batches(2, 25)
    for batch in batches:
        mask = np.array([True, bool(batch["done"][0, 0] < 0.5)])  # agent 1 skips some steps
        loss_e, loss_c = eager.step(batch, mask), compiled.step(batch, mask)
        np.testing.assert_allclose(loss_c, loss_e, rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(compiled.theta, eager.theta, rtol=1e-4, atol=1e-5)
    assert compiled.steps.tolist() == eager.steps.tolist() and 0 < eager.steps[1] < 25
    assert not torch.equal(compiled.theta, Learner(LAYOUT, learner_spec(configs)).theta)  # it did learn


def test_compiled_an_agents_weights_do_not_depend_on_its_population(tiny: Config):
    configs = _population(tiny)
    batches = _batches(2, 30)
    together = Learner(LAYOUT, learner_spec(configs), step_fn=compiling.step_function(True))
    _train(together, batches, slice(0, 2))
    for k in range(2):
        alone = Learner(LAYOUT, learner_spec(configs[k:k + 1]), step_fn=compiling.step_function(True))
        _train(alone, batches, slice(k, k + 1))
        assert torch.equal(alone.theta[0], together.theta[k])
        assert torch.equal(alone.tensors["adam_v"][0], together.tensors["adam_v"][k])


def test_compiled_training_builds_its_graph_once_and_never_again(tiny: Config, tmp_path: Path):
    from torch._dynamo.utils import counters

    torch._dynamo.reset()  # forget graphs of earlier tests (the disk cache keeps this cheap)
    before = counters["stats"]["unique_graphs"]
    result = lunar_dqn.train(tiny.replace(compile="on"), tmp_path / "run", seeds=2, workers=1)  # the shapes below
    assert counters["stats"]["unique_graphs"] - before == 1  # the warm-up's graph is the one training used
    assert 0 < result.compile_s < result.wall_s


def test_compiled_training_is_deterministic_and_resumes_exactly(tiny: Config, tmp_path: Path, monkeypatch,
                                                               capsys):
    config = tiny.replace(compile="on")
    full = lunar_dqn.train(config, tmp_path / "full", seeds=2, workers=1)
    again = lunar_dqn.train(config, tmp_path / "again", seeds=2, workers=1)
    assert [t["rewards"] for t in full.tests] == [t["rewards"] for t in again.tests]
    assert torch.equal(lunar_dqn.load(tmp_path / "full").theta, lunar_dqn.load(tmp_path / "again").theta)
    cut = lunar_dqn.train(config, tmp_path / "cut", seeds=2, workers=1, on_evaluation=stop_at_evaluation(1))
    assert cut.interrupted and cut.env_steps == [config.eval_every] * 2
    assert load_checkpoint(tmp_path / "cut" / rundir.CHECKPOINT)[1]["compiled"] is True
    # resumed where this config resolves to eager (compile: auto on a machine without a compiler):
    # the checkpoint's compiled step cannot be rebuilt there, so resume refuses in one line
    with monkeypatch.context() as m:
        m.setattr(compiling, "resolve_compile", lambda spec, device: (False, "compile auto: running eager"))
        m.setattr(compiling, "compile_works", lambda device="cpu": "torch.compile needs a C++ compiler (test)")
        from lunar_dqn.cli import main

        assert main(["resume", str(tmp_path / "cut"), "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert "was trained with a compiled gradient step, but torch.compile needs a C++ compiler (test)" in err
        assert "Traceback" not in err and err.count("error:") == 1
    lunar_dqn.resume(tmp_path / "cut")
    assert torch.equal(lunar_dqn.load(tmp_path / "cut").theta, lunar_dqn.load(tmp_path / "full").theta)
    cut_rows = (tmp_path / "cut" / rundir.EPISODES).read_text().splitlines()
    full_rows = (tmp_path / "full" / rundir.EPISODES).read_text().splitlines()
    assert [r.rsplit(",", 1)[0] for r in cut_rows] == [r.rsplit(",", 1)[0] for r in full_rows]  # wall time aside


def test_an_eager_checkpoint_resumes_eager_where_the_config_would_compile(tiny: Config, tmp_path: Path, monkeypatch):
    config = tiny.replace(compile="off", env_steps=1500)
    lunar_dqn.train(config, tmp_path / "full", seeds=2, workers=1)
    lunar_dqn.train(config, tmp_path / "cut", seeds=2, workers=1, on_evaluation=stop_at_evaluation(1))
    steps_with = []
    real = compiling.step_function
    monkeypatch.setattr(compiling, "resolve_compile", lambda spec, device: (True, ""))  # e.g. compile: auto here
    monkeypatch.setattr(compiling, "step_function", lambda compiled: steps_with.append(compiled) or real(compiled))
    lunar_dqn.resume(tmp_path / "cut")
    assert steps_with[-1] is False  # it steps the way the checkpoint was trained: eager
    assert torch.equal(lunar_dqn.load(tmp_path / "cut").theta, lunar_dqn.load(tmp_path / "full").theta)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA GPU here (the compiled CUDA path runs where one is)")
def test_the_compiled_step_on_cuda_matches_the_cpu(tiny: Config):
    configs = _population(tiny)
    cpu = Learner(LAYOUT, learner_spec(configs))
    gpu = Learner(LAYOUT, learner_spec(configs), device="cuda", step_fn=compiling.step_function(True))
    for batch in _batches(2, 10):
        loss_cpu = cpu.step(batch, np.ones(2, bool))
        loss_gpu = gpu.step({n: v.cuda() for n, v in batch.items()}, np.ones(2, bool))
        np.testing.assert_allclose(loss_gpu, loss_cpu, rtol=1e-3, atol=1e-5)
    torch.testing.assert_close(gpu.theta.cpu(), cpu.theta, rtol=1e-3, atol=1e-4)


def test_compiled_kernels_are_cached_in_the_users_cache_folder(tmp_path: Path):
    import os
    import subprocess
    import sys

    code = ("from lunar_dqn.training import compiling; compiling.compiled_step(); "
            "from torch._inductor.runtime.cache_dir_utils import cache_dir; print(cache_dir())")
    env = {k: v for k, v in os.environ.items() if k != "TORCHINDUCTOR_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**env, "XDG_CACHE_HOME": str(tmp_path)}).stdout.strip()
    assert out == str(tmp_path / "lunar-dqn" / "inductor")
