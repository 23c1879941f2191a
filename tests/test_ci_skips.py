"""The conftest rule: a skip of a test CI must run fails the run where LUNAR_DQN_CI_REQUIRE says so."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

SAMPLE = '''
import pytest

@pytest.mark.ci_required("faults")
def test_needs_mounts():
    pytest.skip("cannot mount a tmpfs here")

def test_needs_a_gpu():
    pytest.skip("no CUDA GPU")
'''


def _pytest(folder: Path, require: str | None) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "LUNAR_DQN_CI_REQUIRE"}
    if require is not None:
        env["LUNAR_DQN_CI_REQUIRE"] = require
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", str(folder)],
                          capture_output=True, text=True, env=env, cwd=folder)


def test_a_required_skip_fails_and_an_allowed_one_stays_a_skip(tmp_path: Path):
    shutil.copy(Path(__file__).with_name("conftest.py"), tmp_path / "conftest.py")
    (tmp_path / "test_sample.py").write_text(SAMPLE)
    free = _pytest(tmp_path, None)
    assert free.returncode == 0 and "2 skipped" in free.stdout, free.stdout
    assert "SKIPPED" in free.stdout and "cannot mount a tmpfs here" in free.stdout  # -rs names it and why
    strict = _pytest(tmp_path, "faults,chromium")
    assert strict.returncode == 1 and "1 failed" in strict.stdout and "1 skipped" in strict.stdout, strict.stdout
    assert "requires the faults tests to run here: cannot mount a tmpfs here" in strict.stdout
    typo = _pytest(tmp_path, "fault")
    assert typo.returncode != 0 and "unknown groups ['fault']" in typo.stderr + typo.stdout
