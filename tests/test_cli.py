"""The ``lunar-dqn`` command end to end.

Bad input must give exit code 2, one line on stderr, no traceback and no run directory; the
happy path trains a tiny two-agent population once (module fixture, through the real entry point
in a subprocess) and checks every file and command that reads it, by value. Most commands run
in-process through ``lunar_dqn.cli.main`` (an interpreter start costs seconds here); a few run
through ``python -m lunar_dqn.cli`` to keep the entry point itself covered.
"""

from __future__ import annotations

import csv
import json
import os
import pickle
import subprocess
from pathlib import Path

import pytest
import yaml
from conftest import run_cli

# A tiny run: 2 agents x 2000 env steps, a 2 x 3 episode test.
TINY = ["--seeds", "2", "--set", "hidden_sizes=[32,32]", "--set", "env_steps=2000", "--set", "learning_starts=200",
        "--set", "memory_size=2000", "--set", "batch_size=32", "--set", "test_trials=2", "--set", "test_episodes=3",
        "--set", "eval_every=1000", "--set", "eval_episodes=2", "--set", "checkpoint_every=5"]


def assert_bad_input(proc: subprocess.CompletedProcess[str], fragment: str = "") -> str:
    """Exit 2, exactly one non-empty line on stderr (containing ``fragment``), nothing on
    stdout, no traceback anywhere. Returns the line."""
    both = proc.stdout + proc.stderr
    assert "Traceback" not in both, both
    assert proc.returncode == 2, both
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].strip(), f"expected one stderr line, got {lines!r}"
    assert proc.stdout.strip() == "", proc.stdout
    assert fragment in lines[0], f"{fragment!r} not in {lines[0]!r}"
    return lines[0]


# ------------------------------------------------------------------------------------------
# 1. bad config / CLI input to `train`

# (id, args, files to write into cwd first, fragment the error line must contain)
BAD_TRAIN = [pytest.param(*case, id=case[0]) for case in [
    ("gamma_above_1", ["--set", "gamma=1.5"], {}, "gamma"),
    ("negative_lr", ["--set", "learning_rate=-0.001"], {}, "learning_rate"),
    ("batch_over_memory", ["--set", "batch_size=100", "--set", "memory_size=50"], {}, "batch_size"),
    ("unknown_key", ["--set", "gama=0.9"], {}, "did you mean 'gamma'"),
    ("bool_wrong_type", ["--set", "double_dqn=maybe"], {}, "double_dqn"),
    ("list_wrong_type", ["--set", "hidden_sizes=abc"], {}, "hidden_sizes"),
    ("unknown_env", ["--set", "env_id=NoSuchEnv-v0"], {}, "NoSuchEnv-v0"),
    ("continuous_env", ["--set", "env_id=LunarLanderContinuous-v3"], {}, "discrete"),
    ("unknown_env_kwarg", ["--set", "env_kwargs={no_such_kw: 1}"], {}, "no_such_kw"),
    ("missing_config", ["--config", "missing.yaml"], {}, "missing.yaml"),
    ("malformed_yaml", ["--config", "bad.yaml"], {"bad.yaml": "gamma: [1, 2\n"}, "not valid YAML"),
    ("yaml_list", ["--config", "list.yaml"], {"list.yaml": "- gamma\n- 0.9\n"}, "mapping"),
    ("yaml_unknown_preset", ["--config", "p.yaml"], {"p.yaml": "preset: nope\n"}, "unknown preset 'nope'"),
    ("unknown_preset", ["--preset", "nope"], {}, "unknown preset 'nope'"),
    ("zero_seeds", ["--seeds", "0"], {}, "--seeds"),
    ("non_int_seeds", ["--seeds", "x"], {}, "--seeds"),
    ("set_without_equals", ["--set", "foo"], {}, "foo"),
    ("unknown_device", ["--device", "tpu"], {}, "tpu"),
    ("two_budgets", ["--set", "episodes=10", "--set", "env_steps=10"], {}, "budget"),
    ("gravity_out_of_range", ["--set", "env_kwargs={gravity: -99}"], {}, "gravity"),
]]



@pytest.mark.parametrize(("case", "args", "files", "fragment"), BAD_TRAIN)
def test_train_bad_input(tmp_path: Path, case: str, args: list[str], files: dict[str, str], fragment: str) -> None:
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    out = tmp_path / "run"
    proc = run_cli("train", "--no-progress", "--out", out, *args, cwd=tmp_path)
    assert_bad_input(proc, fragment)
    assert not out.exists(), f"{case}: a run directory was left behind"
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("args", [["train", "--set", "gamma=1.5"], ["trian"]], ids=["config_value", "usage"])
def test_bad_input_through_the_entry_point(tmp_path: Path, args: list[str]) -> None:
    assert_bad_input(run_cli(*args, "--out", tmp_path / "run", cwd=tmp_path, entry_point=True))
    assert not (tmp_path / "run").exists()


# The usual mistakes get a message that says the fix (not argparse's generic words).
MISTAKES = [pytest.param(*case, id=case[0]) for case in [
    ("option_for_a_key", ["train", "--episodes", "5"], "--set episodes=5"),
    ("option_for_a_key_eq", ["train", "--gamma=0.9"], "--set gamma=0.9"),
    ("set_with_a_space", ["train", "--set", "gamma", "0.9"], "--set gamma=0.9"),
    ("set_unquoted", ["train", "--set", "env_kwargs={enable_wind:", "true}"],
     "quote it: --set 'env_kwargs={enable_wind: true}'"),
    ("command_typo", ["trian"], "did you mean 'train'?"),
    ("config_command_typo", ["config", "shw"], "did you mean 'show'?"),
    ("experiment_typo", ["experiment", "plan", "gama"], "did you mean 'gamma'?"),
    ("continuous_kwarg", ["train", "--no-progress", "--set", "env_kwargs={continuous: true}"],
     "drop continuous from env_kwargs"),
]]


@pytest.mark.parametrize(("case", "args", "fragment"), MISTAKES)
def test_usual_mistakes_say_the_fix(tmp_path: Path, case: str, args: list[str], fragment: str) -> None:
    line = assert_bad_input(run_cli(*args, cwd=tmp_path), fragment)
    assert "unrecognized arguments" not in line and "invalid choice" not in line
    if case == "continuous_kwarg":
        assert "use LunarLander-v3" not in line   # the user is on v3 already
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("command", [["train"], ["resume"], ["experiment", "report"], ["evaluate"], ["config", "show"]])
def test_every_command_explains_itself(tmp_path: Path, command: list[str]) -> None:
    proc = run_cli(*command, "--help", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    paragraphs = proc.stdout.split("\n\n")
    assert not paragraphs[1].startswith(("positional arguments", "options")), proc.stdout   # a description


def test_help_does_not_break_names_across_lines(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COLUMNS", "80")  # argparse wraps to the terminal's width, read from COLUMNS
    proc = run_cli("reproduce", "--help", cwd=tmp_path)
    words = proc.stdout.split()
    assert "epsilon_start," in words and "learning_rate," in words, proc.stdout


def test_evaluate_a_runs_config_says_pass_the_directory(tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text("agents: []\n")
    (run / "model.safetensors").write_bytes(b"not read")
    line = assert_bad_input(run_cli("evaluate", run / "config.yaml", cwd=tmp_path), "pass the run directory")
    assert "retrain" not in line and str(run) in line


def test_version(tmp_path: Path) -> None:
    from lunar_dqn import __version__

    proc = run_cli("--version", cwd=tmp_path, entry_point=True)
    assert proc.returncode == 0 and proc.stdout.strip() == f"lunar-dqn {__version__}", proc.stdout + proc.stderr


def test_a_population_config_reruns_every_agent_or_refuses(tmp_path: Path) -> None:
    from lunar_dqn.config import make_config
    from lunar_dqn.io import rundir

    run = tmp_path / "run"
    run.mkdir()
    rundir.save_configs(run, [make_config(overrides={"seed": s, "env_steps": 3000}) for s in (0, 1)])
    shown = run_cli("config", "show", "--config", run / "config.yaml", cwd=tmp_path)
    assert shown.returncode == 0, shown.stderr
    assert [a["seed"] for a in yaml.safe_load(shown.stdout)["agents"]] == [0, 1]
    assert_bad_input(run_cli("train", "--config", run / "config.yaml", "--seeds", "3", "--out", tmp_path / "b",
                             cwd=tmp_path), "drop --seeds")
    assert_bad_input(run_cli("train", "--config", run / "config.yaml", "--seed", "3", "--out", tmp_path / "b",
                             cwd=tmp_path), "same one")
    assert not (tmp_path / "b").exists()


# ------------------------------------------------------------------------------------------
# 2. an --out directory that is already in use


@pytest.mark.parametrize("holds", ["another run", "other files"])
def test_train_refuses_used_out_dir(tmp_path: Path, holds: str) -> None:
    out = tmp_path / "run"
    out.mkdir()
    files = {"notes.txt": b"keep me\n"}
    if holds == "another run":
        files["config.yaml"] = b"agents: []\n"
    for name, data in files.items():
        (out / name).write_bytes(data)
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()}
    proc = run_cli("train", "--no-progress", "--out", out, "--set", "env_steps=10", cwd=tmp_path)
    line = assert_bad_input(proc, holds)
    assert ("resume" in line) == (holds == "another run"), line   # resume only continues a run
    after = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()}
    assert after == before


# ------------------------------------------------------------------------------------------
# 4. happy path: train once, then read the run with every command


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess[str]]:
    cwd = tmp_path_factory.mktemp("cli_run")
    run_dir = cwd / "run"
    proc = run_cli("train", "--no-progress", "--out", run_dir, *TINY, cwd=cwd, timeout=300, entry_point=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return run_dir, proc


def test_train_writes_the_run_directory(trained: tuple[Path, subprocess.CompletedProcess[str]]) -> None:
    run_dir, proc = trained
    assert "Traceback" not in proc.stdout + proc.stderr
    assert "solved" in proc.stdout, proc.stdout
    assert proc.stdout.count("tested weights: ") == 2, proc.stdout   # which weights each agent's test used
    import re

    import numpy as np

    from lunar_dqn.core.stats import bootstrap_ci, iqm

    means = np.array([a["mean"] for a in json.loads((run_dir / "test.json").read_text())["agents"]])
    found = re.search(r"over 2 agents: IQM (\S+) \(95% bootstrap CI (\S+) to (\S+)\), median (\S+), min (\S+), "
                      r"max (\S+)\n", proc.stdout)
    assert found, proc.stdout
    lo, hi = bootstrap_ci(means)
    expected = [iqm(means), lo, hi, np.median(means), means.min(), means.max()]
    assert list(found.groups()) == [f"{v:.1f}" for v in expected]

    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert [a["seed"] for a in config["agents"]] == [0, 1]
    assert all(a["hidden_sizes"] == [32, 32] and a["env_steps"] == 2000 for a in config["agents"])

    with (run_dir / "episodes.csv").open(newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["agent", "episode", "env_steps", "reward", "length", "epsilon", "loss", "env", "wall_s"]
    assert {r[0] for r in rows[1:]} == {"0", "1"}

    evals = (run_dir / "evaluations.csv").read_text().splitlines()
    assert evals[0].startswith("agent,env_steps,") and len(evals) > 1

    test = json.loads((run_dir / "test.json").read_text())
    assert len(test["agents"]) == 2
    for agent in test["agents"]:
        assert len(agent["trial_means"]) == 2
        assert len(agent["rewards"]) == 2 and all(len(r) == 3 for r in agent["rewards"])
        assert agent["epsilon"] == 0

    for name in ("model.safetensors", "checkpoint/state.safetensors", "learning_curve.png"):
        assert (run_dir / name).is_file() and (run_dir / name).stat().st_size > 0, name
    assert list(run_dir.glob("events.out.tfevents.*"))


def test_evaluate_run_dir_json(trained: tuple[Path, subprocess.CompletedProcess[str]]) -> None:
    run_dir, _ = trained
    proc = run_cli("evaluate", run_dir, "--trials", "2", "--episodes", "3", "--json", cwd=run_dir.parent)
    assert proc.returncode == 0, proc.stderr
    agents = json.loads(proc.stdout)["agents"]
    # the same weights, trials, episodes, seeds and ε as the run's own final test: the same numbers
    tested = json.loads((run_dir / "test.json").read_text())["agents"]
    assert [a["rewards"] for a in agents] == [t["rewards"] for t in tested]
    assert [a["trial_means"] for a in agents] == [t["trial_means"] for t in tested]
    assert [a["mean"] for a in agents] == [t["mean"] for t in tested]


def test_evaluate_one_agent(trained: tuple[Path, subprocess.CompletedProcess[str]]) -> None:
    run_dir, _ = trained
    proc = run_cli("evaluate", run_dir, "--agent", "1", "--trials", "1", "--episodes", "2", "--json",
                   cwd=run_dir.parent)
    assert proc.returncode == 0, proc.stderr
    agents = json.loads(proc.stdout)["agents"]
    import lunar_dqn

    assert agents == lunar_dqn.evaluate(lunar_dqn.load(run_dir, agent=1), 1, 2)  # the CLI is the API, printed
    assert len(agents) == 1 and [len(r) for r in agents[0]["rewards"]] == [2]


def test_evaluate_with_exploration(trained: tuple[Path, subprocess.CompletedProcess[str]]) -> None:
    import lunar_dqn

    run_dir, _ = trained
    args = ("evaluate", run_dir, "--agent", "0", "--trials", "1", "--episodes", "3", "--json", "--seed", "4")
    greedy = json.loads(run_cli(*args, cwd=run_dir.parent).stdout)["agents"][0]
    proc = run_cli(*args, "--epsilon", "0.5", cwd=run_dir.parent)
    assert proc.returncode == 0, proc.stderr
    explored = json.loads(proc.stdout)["agents"][0]
    assert explored["epsilon"] == 0.5 and greedy["epsilon"] == 0
    assert explored["rewards"] != greedy["rewards"]  # random actions half the time: other episodes
    again = lunar_dqn.evaluate(lunar_dqn.load(run_dir, agent=0), 1, 3, 0.5, 4)[0]
    assert again["rewards"] == explored["rewards"]  # ε's coins come from fixed streams: repeatable


def test_evaluate_missing_agent(trained: tuple[Path, subprocess.CompletedProcess[str]]) -> None:
    run_dir, _ = trained
    assert_bad_input(run_cli("evaluate", run_dir, "--agent", "5", cwd=run_dir.parent), "agent 5")


@pytest.mark.parametrize(("flag", "value"), [("--trials", "0"), ("--epsilon", "2")])
def test_evaluate_bad_options(trained: tuple[Path, subprocess.CompletedProcess[str]], flag: str, value: str) -> None:
    run_dir, _ = trained
    assert_bad_input(run_cli("evaluate", run_dir, flag, value, cwd=run_dir.parent), flag)


def test_resume_completed_run(trained: tuple[Path, subprocess.CompletedProcess[str]]) -> None:
    run_dir, _ = trained
    before = (run_dir / "test.json").read_bytes()
    assert_bad_input(run_cli("resume", run_dir, "--no-progress", cwd=run_dir.parent), "complete")
    assert (run_dir / "test.json").read_bytes() == before


def test_config_show_run_config(trained: tuple[Path, subprocess.CompletedProcess[str]]) -> None:
    run_dir, _ = trained
    proc = run_cli("config", "show", "--config", run_dir / "config.yaml", cwd=run_dir.parent)
    assert proc.returncode == 0, proc.stderr
    shown = yaml.safe_load(proc.stdout)["agents"]
    assert [a["seed"] for a in shown] == [0, 1]
    assert all(a["hidden_sizes"] == [32, 32] and a["env_steps"] == 2000 for a in shown)


def test_rerunning_a_runs_config_trains_the_same_population(
        trained: tuple[Path, subprocess.CompletedProcess[str]]) -> None:
    run_dir, _ = trained
    again = run_dir.parent / "again"
    proc = run_cli("train", "--no-progress", "--config", run_dir / "config.yaml", "--out", again,
                   cwd=run_dir.parent, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert yaml.safe_load((again / "config.yaml").read_text())["agents"] == \
        yaml.safe_load((run_dir / "config.yaml").read_text())["agents"]
    def rows(run: Path) -> list[list[str]]:
        with (run / "episodes.csv").open(newline="") as handle:
            return [r[:-1] for r in csv.reader(handle)]  # wall_s aside

    assert rows(again) == rows(run_dir) and len(rows(run_dir)) > 10
    assert [a["rewards"] for a in json.loads((again / "test.json").read_text())["agents"]] == \
        [a["rewards"] for a in json.loads((run_dir / "test.json").read_text())["agents"]]


def test_config_presets(tmp_path: Path) -> None:
    proc = run_cli("config", "presets", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    names = [line.split()[0] for line in proc.stdout.splitlines() if line.strip()]
    assert {"default", "paper"} <= set(names)


def test_config_show_paper(tmp_path: Path) -> None:
    proc = run_cli("config", "show", "--preset", "paper", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    shown = yaml.safe_load(proc.stdout)
    assert shown["target_update"] == 0 and shown["truncation"] == "terminal"
    assert "target_update: 0\n" in proc.stdout and "truncation: terminal\n" in proc.stdout


# ------------------------------------------------------------------------------------------
# 3. model files that are not ours, or broken


class _MakesMarker:
    """Unpickling this creates (opens for writing) ``path``."""

    def __init__(self, path: str):
        self.path = path

    def __reduce__(self) -> tuple[object, tuple[str, str]]:
        return (open, (self.path, "w"))


def _write_model(kind: str, path: Path, real: Path, marker: Path) -> None:
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "truncated":
        data = real.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif kind == "random":
        path.write_bytes(os.urandom(4096))
    elif kind == "foreign_safetensors":
        import torch
        from safetensors.torch import save_file

        save_file({"x": torch.zeros(3)}, str(path))
    elif kind == "pickle":
        path.write_bytes(pickle.dumps({"theta": _MakesMarker(str(marker))}))
    elif kind == "torch_save":
        import torch

        torch.save({"theta": _MakesMarker(str(marker))}, str(path))
    else:
        raise AssertionError(kind)


def test_pickle_payload_works(tmp_path: Path) -> None:
    """The payload used below really does create its marker when unpickled (so its absence there means
    the file was never unpickled)."""
    marker = tmp_path / "marker"
    pickle.loads(pickle.dumps(_MakesMarker(str(marker)))).close()
    assert marker.exists()


@pytest.mark.parametrize("kind", ["missing", "empty", "truncated", "random", "foreign_safetensors", "pickle",
                                  "torch_save"])
def test_evaluate_bad_model_file(trained: tuple[Path, subprocess.CompletedProcess[str]], tmp_path: Path,
                                 kind: str) -> None:
    run_dir, _ = trained
    marker = tmp_path / "MARKER"
    model = tmp_path / "model.safetensors"
    if kind != "missing":
        _write_model(kind, model, run_dir / "model.safetensors", marker)
    assert_bad_input(run_cli("evaluate", model, "--trials", "1", "--episodes", "1", cwd=tmp_path), "model.safetensors")
    assert not marker.exists(), "loading the model file executed code from it"
