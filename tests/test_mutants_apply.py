"""tools/mutants.py's seeded faults still apply: each one's text occurs exactly once in its file
(a refactor that moves the text makes a mutation STALE, and a stale one can kill nothing)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _mutations():
    spec = importlib.util.spec_from_file_location("mutants", ROOT / "tools" / "mutants.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["mutants"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module.MUTATIONS


@pytest.mark.parametrize("mutation", _mutations(), ids=lambda m: m.name)
def test_every_mutation_applies_once(mutation):
    text = (ROOT / "src" / "lunar_dqn" / mutation.file).read_text()
    assert text.count(mutation.old) == 1, f"{mutation.name}: its text occurs {text.count(mutation.old)} times"
    assert mutation.old != mutation.new
    for test in mutation.tests:
        assert (ROOT / "tests" / test).is_file(), test


def test_every_module_of_the_mutation_tool_names_files_that_exist():
    """tools/mutation.py's MODULES: each module's file and test files exist (a stale path after a
    move makes mutmut mutate nothing, and a score of nothing proves nothing)."""
    spec = importlib.util.spec_from_file_location("mutation_tool", ROOT / "tools" / "mutation.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for name, (source, tests) in module.MODULES.items():
        assert (ROOT / "src" / "lunar_dqn" / source).is_file(), f"{name}: {source}"
        for test in tests:
            assert (ROOT / "tests" / test.partition("::")[0]).is_file(), f"{name}: {test}"
