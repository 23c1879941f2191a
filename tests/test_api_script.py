"""The Python API from a user's script: the README's example runs as pasted (from a file and from
standard input), ``train`` stays in the calling process unless ``workers`` is given, and a script
that cannot start workers is told why in one line, leaving nothing behind."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "OMP_NUM_THREADS": "1"}


def readme_example() -> str:
    """The code block of the README's "Python API" section."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Python API"):]
    return re.search(r"```python\n(.*?)```", section, re.S)[1]


def run_script(code: str, where: Path, stdin: bool, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    script = where / "demo.py"
    script.write_text(code)
    if stdin:
        with script.open() as handle:
            return subprocess.run([sys.executable, "-"], stdin=handle, cwd=where, capture_output=True, text=True,
                                  env=ENV, timeout=timeout)
    return subprocess.run([sys.executable, str(script)], cwd=where, capture_output=True, text=True, env=ENV,
                          timeout=timeout)


def test_the_readme_example_defines_what_it_uses():
    code = readme_example()
    assert "lunar_dqn.train(" in code
    assert 'if __name__ == "__main__":' in code  # the comment invites workers=N, which needs the guard (issue 46)
    assert "resume(" not in code.replace("# ", "")  # resuming a finished run is refused
    for name in ("obs", "batch"):
        uses = re.search(rf"\b{name}\b", code)
        assert uses is None or re.search(rf"^\s*{name}\b.*=|^\s*{name}, ", code, re.M), f"{name} is used undefined"


@pytest.mark.parametrize("stdin", [False, True], ids=["file", "stdin"])
def test_the_readme_example_runs_as_pasted(tmp_path: Path, stdin: bool):
    done = run_script(readme_example(), tmp_path, stdin)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "FileNotFoundError" not in done.stderr
    runs = list((tmp_path / "runs").iterdir())
    assert len(runs) == 1 and (runs[0] / "test.json").is_file()
    assert not (runs[0] / "workers").exists()


def test_the_readme_example_runs_with_the_workers_its_comment_invites(tmp_path: Path):
    code = readme_example()
    assert "seeds=2)" in code and "workers=2" in code
    done = run_script(code.replace("seeds=2)", "seeds=2, workers=2)", 1), tmp_path, stdin=False)
    assert done.returncode == 0, done.stderr[-3000:]
    runs = list((tmp_path / "runs").iterdir())
    assert len(runs) == 1 and (runs[0] / "test.json").is_file()


UNGUARDED = """
import lunar_dqn
config = lunar_dqn.make_config("default", overrides={"env_steps": 300, "learning_starts": 64, "batch_size": 32,
                                                      "test_trials": 1, "test_episodes": 1, "compile": "off"})
lunar_dqn.train(config, "runs/demo", seeds=2, workers=2)
print("trained")
"""


def test_workers_from_a_script_without_a_main_guard_fail_in_one_line_and_leave_nothing(tmp_path: Path):
    done = run_script(UNGUARDED, tmp_path, stdin=False, timeout=240)
    assert done.returncode == 1
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr[-3000:]  # no traceback (issue 46)
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("lunar_dqn: error: ")
    assert "worker 0 could not start" in last or "worker 1 could not start" in last, done.stderr[-3000:]
    assert 'if __name__ == "__main__":' in last and "leave out workers=" in last
    assert "already holds another run" not in done.stderr  # the workers did not re-run the training
    assert "trained" not in done.stdout
    assert not (tmp_path / "runs" / "demo").exists()  # no config.yaml, .lock or workers/ left behind


def test_workers_from_standard_input_are_refused_before_anything_is_written(tmp_path: Path):
    done = run_script(UNGUARDED, tmp_path, stdin=True, timeout=120)
    assert done.returncode == 1
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr[-3000:]  # no traceback (issue 46)
    last = done.stderr.strip().splitlines()[-1]
    assert "cannot start from a script read from <stdin>" in last and "leave out workers=" in last, done.stderr
    assert "FileNotFoundError" not in done.stderr
    assert not (tmp_path / "runs").exists()


def test_train_runs_in_this_process_unless_workers_is_given(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    import lunar_dqn
    from lunar_dqn.jobs import shares

    def no_workers(*_args, **_kwargs):
        raise AssertionError("train started worker processes without workers=")

    monkeypatch.setattr(shares, "train_sharded", no_workers)
    config = lunar_dqn.make_config("default", overrides={
        "env_steps": 100, "learning_starts": 64, "batch_size": 32, "eval_every": 0, "test_trials": 1,
        "test_episodes": 1, "compile": "off"})
    result = lunar_dqn.train(config, tmp_path / "run", seeds=2)
    assert result.env_steps == [100, 100]


def test_a_crashed_worker_is_one_line_naming_the_exception():
    from lunar_dqn.jobs.backends import _last_line

    trace = ('Traceback (most recent call last):\n  File "/x/lunar_dqn/train.py", line 12, in run\n    1 / 0\n'
             "ZeroDivisionError: division by zero\n")
    assert _last_line(trace) == "ZeroDivisionError: division by zero (at train.py:12)"


def test_a_one_line_error_caught_by_the_script_is_an_ordinary_exception():
    import pytest

    from lunar_dqn.errors import LunarDQNError, one_line_if_uncaught

    with pytest.raises(LunarDQNError, match="boom"):
        raise one_line_if_uncaught(LunarDQNError("boom"))
