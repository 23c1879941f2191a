"""benchmarks/_report.py, which rewrites docs/benchmarks.md: it replaces only its own script's
older table, keeps every other section, and stamps the commit and the machine load; and the parts
of benchmark scripts that decide what their tables say (time_to_solve's state, memory's slopes)."""

from __future__ import annotations

import importlib.util
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from lunar_dqn.training.population import learner_spec

_PATH = Path(__file__).resolve().parent.parent / "benchmarks" / "_report.py"
_spec = importlib.util.spec_from_file_location("bench_report", _PATH)
report = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(report)

DOCS = """# Benchmarks

Header text.

## Throughput (2026-12-14)

old throughput

## Memory (2026-12-14)

memory table

## Old name of the throughput table (2026-12-13)

older still

## Notes (2026-12-14, written by hand)

a note
"""


def test_publish_replaces_its_own_older_tables_and_keeps_the_rest(tmp_path: Path):
    docs = tmp_path / "benchmarks.md"
    docs.write_text(DOCS)
    report.publish("## Throughput (2026-12-15)\n\nCommand: `x`  \nnew throughput\n", path=docs,
                   replaces=("Old name of the throughput table",))
    text = docs.read_text()
    assert "old throughput" not in text and "older still" not in text
    assert text.count("## Throughput") == 1 and text.rstrip().endswith("new throughput")
    for kept in ("Header text.", "## Memory (2026-12-14)\n\nmemory table", "## Notes (2026-12-14, written by hand)"):
        assert kept in text
    stamp = re.search(r"## Throughput \(2026-12-15\)\n\nCommit: `([^`]+)`; machine load: other processes used "
                      r"([0-9.]+|nan) of \d+ cores", text)
    assert stamp and re.match(r"[0-9a-f]{10}( \+ uncommitted changes)?$|unknown", stamp.group(1)), text


def test_publish_without_writing_leaves_the_file_alone(tmp_path: Path, capsys):
    docs = tmp_path / "benchmarks.md"
    docs.write_text(DOCS)
    report.publish("## Memory (2026-12-15)\n\nnew\n", write=False, path=docs)
    assert docs.read_text() == DOCS and "Commit: `" in capsys.readouterr().out


def _script(name: str):
    """Import benchmarks/<name>.py as a module (the scripts import _report by name)."""
    folder = str(_PATH.parent)
    if folder not in sys.path:
        sys.path.insert(0, folder)
    spec = importlib.util.spec_from_file_location(f"bench_{name}", _PATH.with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_time_to_solve_keeps_finished_seeds_and_refuses_another_runs_state(tmp_path: Path, capsys):
    tts = _script("time_to_solve")
    key = {"steps": 100_000, "eval_every": 10_000, "eval_episodes": 100, "trials": 10, "peers": ["sb3"], "code": "abc"}
    path = tmp_path / "state.json"
    assert tts.load_state(path, key, fresh=False) == {"key": key, "seeds": {}}  # nothing yet
    run = tts.Run((50_000, 80.5), 150.0, 240.0, 250.0, 90_000, 0.01)
    seed = {"date": "2026-12-15", "commit": "deadbeef", "raw_env_steps_s": 13_000.0, "lunar-dqn": run.__dict__}
    tts.save_state(path, {"key": key, "seeds": {1000: seed}})
    state = tts.load_state(path, key, fresh=False)
    assert list(state["seeds"]) == [1000] and state["seeds"][1000]["lunar-dqn"]["first"] == [50_000, 80.5]
    assert tts.Run.from_dict(state["seeds"][1000]["lunar-dqn"]) == run  # the stored run comes back whole
    assert tts.load_state(path, key, fresh=True)["seeds"] == {}
    with pytest.raises(SystemExit) as stop:
        tts.load_state(path, {**key, "steps": 3000}, fresh=False)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "steps: 100000 there, 3000 now" in err and "--fresh" in err
    line = tts.provenance(state, [1000], "abc")
    assert "2026-12-15 at commit `deadbeef` (seeds 1000)" in line and "1000: 13,000" in line


def test_memory_growth_is_a_slope_per_quantity_and_unmeasured_ones_are_nan():
    memory = _script("memory")
    now = memory.memory_sample()
    assert now["rss"] > 0 and now["py_blocks"] > 0
    assert (now["heap_used"] >= 0) == (memory.MALLINFO2 is not None)  # glibc: measured; else -1
    mib = 2**20
    # rss grows 3 MiB per 100k steps, the heap stays put, py_blocks grows 500 per 100k
    samples = [(s, {"rss": 100 * mib + 3 * mib * s // 100_000, "heap_used": 7 * mib, "heap_held": -1,
                    "py_blocks": 1000 + 5 * s // 1000}) for s in range(0, 200_001, 10_000)]
    assert memory.growth_per_100k(samples, 50_000) == pytest.approx(3.0)
    assert memory.growth_per_100k(samples, 0, 50_000, key="heap_used") == pytest.approx(0.0, abs=1e-9)
    assert memory.growth_per_100k(samples, 0, key="py_blocks", unit=1) == pytest.approx(500.0)
    assert math.isnan(memory.growth_per_100k(samples, 0, key="heap_held"))  # not measured
    assert math.isnan(memory.growth_per_100k(samples, 190_001))  # fewer than two samples


def test_step_floor_counts_the_flops_of_a_tiny_step_as_by_hand():
    floor = _script("step_floor")
    # 2 -> 3 -> 1, batch 2, double DQN: 3 forward passes; 13 weights (6 + 3 + 3 + 1)
    # a forward: matmuls 2·2·(2·3 + 3·1) = 36, ReLU on 2·3 = 6
    # backward, last layer (3 -> 1): ∂b 2·1, ∂W 2·3·2·1 = 12, ∂x 2·2·1·3 = 12, ReLU mask 2·(2·3) = 12;
    # first layer (2 -> 3): ∂b 2·3 = 6, ∂W 2·2·2·3 = 24
    # then norm and clip 3, Adam 13 per weight: 16·13 = 208
    flops = floor.step_flops((2, 3, 1), 2, double_dqn=True)
    assert flops == {"matmul": 3 * 36 + 12 + 12 + 24, "elementwise": 3 * 6 + (2 + 12 + 6) + 208}
    # without double DQN one forward pass fewer
    assert floor.step_flops((2, 3, 1), 2, double_dqn=False) == {"matmul": 2 * 36 + 48, "elementwise": 2 * 6 + 20 + 208}


def test_step_floor_matmuls_are_the_ones_the_step_makes(monkeypatch):
    """The counted shapes equal the bmm/baddbmm calls of one eager gradient step."""
    import lunar_dqn
    from lunar_dqn.core.learner import Learner
    from lunar_dqn.core.networks import Layout

    floor = _script("step_floor")
    seen = []
    for name in ("bmm", "baddbmm"):
        real = getattr(torch, name)

        def spy(*args, _real=real, **kwargs):
            out = _real(*args, **kwargs)
            a = args[-2]
            seen.append((a.shape[1], a.shape[2], out.shape[2]))
            return out
        monkeypatch.setattr(torch, name, spy)
    for preset in ("default", "paper"):
        config = lunar_dqn.make_config(preset)
        sizes = (8, *config.hidden_sizes, 4)
        learner = Learner(Layout(sizes), learner_spec([config]))
        b = config.batch_size
        gen = torch.Generator().manual_seed(0)
        batch = {"obs": torch.randn(1, b, 8, generator=gen), "next_obs": torch.randn(1, b, 8, generator=gen),
                 "action": torch.randint(0, 4, (1, b), generator=gen), "reward": torch.zeros(1, b),
                 "done": torch.zeros(1, b)}
        seen.clear()
        learner.step(batch, np.ones(1, dtype=bool))
        counted = sorted(shape for m in floor.step_matmuls(sizes, b, config.double_dqn)
                         for shape in [(m.rows, m.inner, m.cols)] * m.count)
        assert sorted(seen) == counted, preset


def test_preset_quality_calls_a_paired_difference_only_where_its_interval_excludes_zero():
    quality = _script("preset_quality")
    assert quality.paired_verdict(np.array([12.0, 8.0, 15.0, 9.0, 11.0]))[3] == "better"
    assert quality.paired_verdict(np.array([-12.0, -8.0, -15.0, -9.0, -11.0]))[3] == "worse"
    mean, lo, hi, verdict = quality.paired_verdict(np.array([30.0, -20.0, 5.0, -10.0, 15.0]))
    assert verdict == "cannot tell" and lo < 0 < hi and mean == pytest.approx(4.0)
    text = quality._paired("replay=prioritized", (np.array([200.0, 250.0]), [50_000, None]),
                           (np.array([210.0, 240.0]), [40_000, 60_000]), 600)
    assert "cannot tell" in text and "seeds solved 1 -> 2" in text and "50,000 -> 40,000" in text


def test_backward_compares_steps_that_make_the_same_update():
    """benchmarks/backward.py's autograd step gives the learner's losses and TD errors bit for bit
    and its weights to float32 rounding, with either Adam, on the paths its presets take (layer
    norm and dueling, double DQN, Huber, n-step; the paper's MSE without a target network)."""
    import lunar_dqn
    from lunar_dqn.core.learner import Learner
    from lunar_dqn.core.networks import Layout

    backward = _script("backward")
    for preset in ("default", "paper"):
        config = lunar_dqn.make_config(preset).replace(hidden_sizes=(16, 8), batch_size=16, learning_starts=16)
        configs = [config.replace(seed=s, learning_rate=config.learning_rate * (1 + s)) for s in range(2)]
        layout = Layout((8, 16, 8, 4), layer_norm=config.layer_norm, dueling=config.dueling)
        steps = {"hand": None, "fused": backward.autograd_steps(backward.fused_adam),
                 "one": backward.autograd_steps(backward.adam_formula)}
        spec = learner_spec(configs)
        learners = {name: Learner(layout, spec) if step is None else Learner(layout, spec, step_fn=step)
                    for name, step in steps.items()}
        mask = np.ones((1, 2), dtype=bool)
        for data in backward.batches(2, config, 2):
            for g in range(config.gradient_steps):  # one step at a time, each from the same weights
                batch = {name: value[g:g + 1] for name, value in data.items()}
                out = {name: learner.learn(batch, mask) for name, learner in learners.items()}
                for name in ("fused", "one"):
                    assert all(np.array_equal(a, b) for a, b in zip(out[name], out["hand"], strict=True)), preset
                    torch.testing.assert_close(learners[name].theta, learners["hand"].theta, rtol=0, atol=1e-6)
                    assert learners[name].steps.tolist() == learners["hand"].steps.tolist()
                    learners[name].tensors = {key: value.clone() for key, value in learners["hand"].tensors.items()}
