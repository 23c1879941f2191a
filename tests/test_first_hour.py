"""What a new user meets in the first hour, from the README alone (issue 46): the README's tries
write under ``runs/`` (git-ignored) and leave the test suite passing, one quick-try test size
everywhere."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

from lunar_dqn.cli import commands as cli

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _section(text: str, heading: str) -> str:
    start = text.index(heading)
    end = text.find("\n## ", start + len(heading))
    return text[start:end if end >= 0 else None]


def _try_it_lines() -> list[str]:
    block = re.search(r"```sh\n(.*?)```", _section(README, "## Try it"), re.S)[1]
    return [re.sub(r"\s+#.*$", "", line) for line in block.splitlines() if line.startswith("lunar-dqn")]


def test_the_readme_tries_write_under_runs_which_git_ignores():
    outs = []
    for line in _try_it_lines():
        words = shlex.split(line)
        outs += [words[i + 1] for i, word in enumerate(words) if word == "--out"]
    assert outs, "the README's Try it writes nothing?"
    for out in outs:
        assert out.startswith("runs/"), f"the README's Try it writes {out} outside runs/"
    assert "/runs/" in (ROOT / ".gitignore").read_text().splitlines()


def test_a_test_does_not_depend_on_the_files_of_the_working_directory(tmp_path: Path):
    """The README's record writes a GIF; run the hint's test where such files lie: it still passes."""
    for name in ("landing.gif", "landing-2.gif", "episodes.gif"):
        (tmp_path / name).write_bytes(b"GIF89a")
    test = ROOT / "tests" / "test_messages.py"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--rootdir", str(ROOT),
                           f"{test}::test_watch_without_a_display_names_the_model_it_was_given"],
                          cwd=tmp_path, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:]


def _quick_sizes(text: str) -> set[str]:
    return set(re.findall(r"--test-trials 1 --test-episodes (\d+)", text))


def test_the_quick_try_has_one_test_size_everywhere():
    train = cli.build_parser()._subparsers._group_actions[0].choices["train"]
    help_text = next(a.help for a in train._actions if "--test-episodes" in a.option_strings)
    size = {str(cli.QUICK_TEST_EPISODES)}
    assert _quick_sizes(help_text) == size
    assert _quick_sizes(README) == size
    assert _quick_sizes((ROOT / "docs" / "cli.md").read_text()) == size


# --- wording (item 8) ------------------------------------------------------------------------

def test_an_unknown_env_id_names_the_nearest_and_how_to_list_them():
    import pytest

    from lunar_dqn.core.envs import make_env
    from lunar_dqn.errors import ConfigError

    with pytest.raises(ConfigError) as caught:
        make_env("NoSuchEnv-v0")
    message = str(caught.value)
    assert ".;" not in message and ".." not in message  # gymnasium's own sentence is not pasted in
    assert message == ("unknown env_id 'NoSuchEnv-v0': Gymnasium has no such environment; this project's env is "
                       "'LunarLander-v3'; list the ids with python -c 'import gymnasium; print(*gymnasium.registry)'")
    with pytest.raises(ConfigError, match=r"did you mean 'LunarLander-v3'\?"):
        make_env("lunarlandr-v3")


def test_config_presets_gives_each_description_whole(capsys):
    assert cli.main(["config", "presets"]) == 0
    lines = capsys.readouterr().out.splitlines()
    fast = next(line for line in lines if line.startswith("fast "))
    assert fast.endswith(".") and "alias of default" in fast and "became the default" in fast  # over two lines
    assert all(line.endswith(".") for line in lines), lines


def test_the_experiment_report_says_1_trial_not_1_trials(tmp_path: Path):
    from lunar_dqn.apps.experiments import report

    (tmp_path / "runs" / "r").mkdir(parents=True)
    (tmp_path / "runs" / "r" / "test.json").write_text(
        '{"agents": [{"trials": 1, "episodes_per_trial": 10, "epsilon": 0.0}]}')
    run = type("Run", (), {"id": "r"})()
    variant = type("Variant", (), {"runs": [run]})()
    text = report._protocol(tmp_path, {"x": {"variants": [variant], "entry": {"spec": {}}}})
    assert text.startswith("Test of every run: 1 trial × 10 episodes at ")


# --- a run that is still training (item 5) ----------------------------------------------------

HOLDER = """
import sys, time
from pathlib import Path
from lunar_dqn.io.rundir import RunLock
lock = RunLock(Path(sys.argv[1]))
print("held", flush=True)
time.sleep(120)
"""


def test_a_run_still_training_is_said_to_be_by_evaluate_record_resume_and_train(tmp_path: Path):
    """Issue 46: evaluate said `has no model.safetensors ... (resume it first)` and resume `is in
    use by process 9654`: each hint was refused when followed."""
    from conftest import run_cli

    from lunar_dqn.config import make_config
    from lunar_dqn.io import rundir

    run = tmp_path / "run"
    run.mkdir()
    rundir.save_configs(run, [make_config("default")])
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(run)], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert holder.stdout.readline().strip() == "held"
        said = f"{run} is still training (process {holder.pid}); its progress shows in the terminal that started it"
        for args in (["evaluate", run], ["record", run, "--out", tmp_path / "x.gif"], ["resume", run],
                     ["train", "--out", run]):  # with progress on: no note before the refusal
            proc = run_cli(*args, cwd=tmp_path)
            assert proc.returncode == 2, (args, proc.stderr)
            assert len(proc.stderr.strip().splitlines()) == 1 and said in proc.stderr, (args, proc.stderr)
            assert f"tensorboard --logdir {run}" in proc.stderr
            assert "resume it first" not in proc.stderr and "in use by" not in proc.stderr
    finally:
        holder.kill()
        holder.wait()
    assert sorted(p.name for p in run.iterdir()) == sorted([rundir.LOCK, rundir.CONFIG])  # nothing written
    proc = run_cli("evaluate", run, cwd=tmp_path)  # the holder gone: the run is unfinished, not training
    assert proc.returncode == 2 and "still training" not in proc.stderr and "resume it first" in proc.stderr


# --- the first seconds and the last of a training (item 4) ------------------------------------

_FIRST_WRITE = """
import json, sys
from lunar_dqn.cli import main

class Stderr:
    def __init__(self):
        self.first = None
    def write(self, text):
        if self.first is None and text.strip():
            self.first = {"text": text, "torch": "torch" in sys.modules}
        return len(text)
    def flush(self):
        pass
    def isatty(self):
        return False

err = sys.stderr = Stderr()
code = main(["train", "--set", "env_steps=300", "--set", "learning_starts=64", "--set", "batch_size=32",
             "--set", "eval_every=0", "--set", "compile=off", "--test-trials", "1", "--test-episodes", "1",
             "--out", sys.argv[1]])
sys.stdout.write(json.dumps({"code": code, **err.first}) + "\\n")
"""


def test_train_says_it_is_starting_before_torch_loads(tmp_path: Path):
    """Issue 46: `--seeds 2` was silent for 8.9 s before its first line."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "OMP_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-c", _FIRST_WRITE, str(tmp_path / "run")], capture_output=True,
                          text=True, env=env, timeout=300)
    first = json.loads(done.stdout.strip().splitlines()[-1])
    assert first["code"] == 0
    assert first["text"].startswith("train: starting 1 agent") and not first["torch"], first


def test_the_test_s_end_says_the_files_are_written_next():
    import io

    from lunar_dqn.apps.terminal import WRITING_NOTE, TrainingProgress
    from lunar_dqn.training.progress import Progress

    stream = io.StringIO()
    show = TrainingProgress(stream=stream, every=0.0)
    show(Progress(phase="test", test_done=3, test_total=10, total_units=100))
    assert WRITING_NOTE not in stream.getvalue()
    show(Progress(phase="test", test_done=10, test_total=10, total_units=100))
    show(Progress(phase="test", test_done=10, test_total=10, total_units=100))  # a late worker's record
    lines = stream.getvalue().splitlines()
    assert lines[-1] == WRITING_NOTE and lines.count(WRITING_NOTE) == 1 and len(lines) == 3, lines


def test_the_summary_counts_the_command_s_own_seconds(tmp_path: Path, capsys, monkeypatch):
    """Issue 46: the summary said `(14 s)` for a run that took 30 s of wall time."""
    import sys
    import time

    import lunar_dqn.apps.train  # noqa: F401  (the module, bound in sys.modules)

    train_mod = sys.modules["lunar_dqn.apps.train"]
    real = train_mod.train

    def slow_train(*args, **kwargs):
        time.sleep(3)  # the start, the test and the files, outside the run's wall_s
        return real(*args, **kwargs)

    monkeypatch.setattr(train_mod, "train", slow_train)
    began = time.monotonic()
    assert cli.main(["train", "--set", "env_steps=300", "--set", "learning_starts=64", "--set", "batch_size=32",
                     "--set", "eval_every=0", "--set", "compile=off", "--test-trials", "1", "--test-episodes", "1",
                     "--out", str(tmp_path / "run"), "--no-progress"]) == 0
    took = time.monotonic() - began
    shown = int(re.search(r"run directory: \S+  \((\d+) s\)", capsys.readouterr().out)[1])
    wall = json.loads((tmp_path / "run" / "test.json").read_text()).get("wall_s")
    assert shown >= 3 and abs(shown - took) <= 1, (shown, took, wall)


# --- no silence over 2 s (item 9) --------------------------------------------------------------

def test_the_python_api_s_train_says_it_is_compiling(tmp_path: Path, monkeypatch, capsys):
    """Issue 46: the Python API's train printed nothing for about 13 s, its compile."""
    import lunar_dqn
    from lunar_dqn.core.learner import gradient_steps
    from lunar_dqn.training import compiling
    from lunar_dqn.training.trainer import BUILDING_NOTE

    monkeypatch.setattr(compiling, "compile_works", lambda device="cpu": "")
    monkeypatch.setattr(compiling, "step_function", lambda compiled: gradient_steps)  # no real build: quick
    config = lunar_dqn.make_config(overrides={"env_steps": 300, "learning_starts": 64, "batch_size": 32,
                                              "eval_every": 0, "test_trials": 1, "test_episodes": 1,
                                              "compile": "on"})
    lunar_dqn.train(config, tmp_path / "run")
    err = capsys.readouterr().err
    assert err.count(BUILDING_NOTE) == 1, err
    lunar_dqn.train(config, tmp_path / "quiet", progress=None)  # None: silent, as asked
    assert capsys.readouterr().err == ""


_TUNE_REPORT = """
import json, sys
from lunar_dqn.cli import main

class Stderr:
    first = None
    def write(self, text):
        if self.first is None and text.strip():
            self.first = {"text": text, "optuna": "optuna" in sys.modules, "matplotlib": "matplotlib" in sys.modules}
        return len(text)
    def flush(self):
        pass

err = sys.stderr = Stderr()
code = main(["tune", "report", sys.argv[1]])
sys.stdout.write(json.dumps({"code": code, **(err.first or {})}) + "\\n")
"""


def test_tune_report_says_what_it_is_doing_before_loading_optuna(tmp_path: Path):
    """Issue 46: `tune report` was silent for 3.2 s (Optuna and the figures)."""
    import shutil

    study = tmp_path / "study"
    shutil.copytree(ROOT / "docs" / "tuning" / "tune_tick", study)
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, "-c", _TUNE_REPORT, str(study)], capture_output=True, text=True, env=env,
                          timeout=300)
    first = json.loads(done.stdout.strip().splitlines()[-1])
    assert first["code"] == 0, done.stderr
    assert first["text"].startswith("tune report: reading the study") and not first["optuna"], first


def test_a_bad_env_or_out_is_refused_in_one_line_before_the_starting_note(tmp_path: Path):
    from conftest import run_cli

    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "notes.txt").write_text("mine")
    for args, says in ((["--set", "env_id=NoSuchEnv-v0"], "unknown env_id"),
                       (["--set", "env_kwargs={gravity: -99}"], "gravity"),
                       (["--out", tmp_path / "used"], "already holds other files")):
        proc = run_cli("train", "--set", "env_steps=300", *args, cwd=tmp_path)  # progress on
        assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and says in proc.stderr, \
            proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["used"]
