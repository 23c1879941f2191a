"""The command line starts at once: ``import lunar_dqn``, building the parser and ``--help``,
``--version``, ``config show`` and refusals import neither torch nor gymnasium (both load only in
the commands that train, evaluate or render). Speed itself is measured by benchmarks/cli_start.py."""

from __future__ import annotations

import json
import subprocess
import sys
from importlib import metadata

import pytest

HEAVY = ("torch", "gymnasium")

_PROBE = """
import contextlib, io, json, sys
import lunar_dqn
from lunar_dqn.cli import build_parser, main
build_parser()
out = io.StringIO()
codes = []
for argv in {argvs!r}:
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        try:
            codes.append(main(argv))
        except SystemExit as exc:
            codes.append(exc.code)
print(json.dumps({{"codes": codes, "loaded": [m for m in {heavy!r} if m in sys.modules]}}))
"""


def _probe(argvs: list[list[str]]) -> dict:
    """Run ``argvs`` through ``cli.main`` in a fresh interpreter; what it loaded and returned."""
    done = subprocess.run([sys.executable, "-c", _PROBE.format(argvs=argvs, heavy=HEAVY)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_import_and_help_load_neither_torch_nor_gymnasium():
    result = _probe([["--help"], ["train", "--help"], ["reproduce", "--help"]])
    assert result["codes"] == [0, 0, 0]
    assert result["loaded"] == []


def test_version_config_show_and_refusals_load_neither_torch_nor_gymnasium():
    result = _probe([["--version"], ["config", "show", "--preset", "paper"], ["train", "--gamma", "2"],
                     ["config", "show", "--set", "gamma=2"], ["trian"]])
    assert result["codes"] == [0, 0, 2, 2, 2]
    assert result["loaded"] == []


# every refusal that needs no env and no model: one line at once, before torch (or gymnasium) loads
LIGHT_REFUSALS = [["train", "--set", "no_such_key=1"], ["train", "--set", "gamma=2"], ["train", "--seeds", "0"],
                  ["train", "--test-episodes", "0"], ["train", "--seeds", "2", "--workers", "0"],
                  ["train", "--config", "nope.yaml"], ["train", "--set", "=3"],
                  ["evaluate", "--pretrained", "--trials", "0"], ["evaluate", "--pretrained", "--epsilon", "2"],
                  ["evaluate"], ["resume", "nowhere"], ["experiment", "plan", "nope"],
                  ["experiment", "plan", "gamma", "--set", "gamma=0.5"], ["tune", "run", "nope.yaml", "--out", "x"],
                  # a model's path, format and agent, a video's name: told from names and a file's header (issue 46)
                  ["evaluate", "runs/nosuchdir"], ["evaluate", "nosuch.safetensors"], ["record", "runs/nosuchdir",
                  "--out", "x.gif"], ["record", "--pretrained", "--out", "x.avi"], ["evaluate", "--pretrained",
                  "--agent", "3"], ["record", "--pretrained", "--agent", "-1", "--out", "x.gif"],
                  ["watch", "--pretrained", "--agent", "3"], ["watch", "runs/nosuchdir"]]


@pytest.mark.parametrize("argv", LIGHT_REFUSALS, ids=lambda a: " ".join(a))
def test_a_refusal_comes_before_torch_loads(argv):
    result = _probe([argv])
    assert result["codes"] == [2]
    assert result["loaded"] == [], f"{argv} loaded {result['loaded']} before refusing"


def test_the_lazy_package_attributes_are_the_api():
    import lunar_dqn
    import lunar_dqn.apps.train  # noqa: F401
    import lunar_dqn.core.evaluate  # noqa: F401  (binding the submodules must not hide the functions)
    from lunar_dqn import config, errors
    from lunar_dqn import train as train_mod
    from lunar_dqn.core import policy
    from lunar_dqn.io import checkpoint

    evaluate_mod = sys.modules["lunar_dqn.core.evaluate"]
    assert lunar_dqn.train is sys.modules["lunar_dqn.apps.train"].train
    assert lunar_dqn.evaluate is evaluate_mod.evaluate and lunar_dqn.load is checkpoint.load
    assert train_mod is lunar_dqn.train  # `from lunar_dqn import train` is the function, as before
    assert lunar_dqn.make_config is config.make_config and lunar_dqn.LunarDQNError is errors.LunarDQNError
    api = {"Config": config.Config, "make_config": config.make_config, "make_configs": config.make_configs,
           "LunarDQNError": errors.LunarDQNError, "Policy": policy.Policy, "evaluate": evaluate_mod.evaluate,
           "load": checkpoint.load, "TrainResult": sys.modules["lunar_dqn.apps.train"].TrainResult,
           "resume": sys.modules["lunar_dqn.apps.train"].resume, "train": sys.modules["lunar_dqn.apps.train"].train}
    assert sorted(lunar_dqn.__all__) == sorted([*api, "__version__"])  # no name more or less than the API
    for name, defined in api.items():
        assert getattr(lunar_dqn, name) is defined, name  # each name is the object its module defines
        assert name in dir(lunar_dqn)
    assert lunar_dqn.__version__ == metadata.version("lunar-dqn")
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        lunar_dqn.nope  # noqa: B018


def test_reproduce_names_the_paper_specs_without_expanding_them():
    from lunar_dqn.apps.experiments.specs import load_spec, paper_names, shipped_names

    assert paper_names() == [n for n in shipped_names() if load_spec(n).paper]


def _seconds(argv: list[str]) -> float:
    """Wall seconds of ``lunar-dqn ARGV`` in a fresh interpreter, the best of two."""
    import time

    times = []
    for _ in range(2):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "lunar_dqn.cli", *argv], capture_output=True, timeout=120)
        times.append(time.perf_counter() - start)
    return min(times)


def test_a_model_or_video_refusal_takes_no_longer_than_a_light_one():
    """Issue 46: ``evaluate runs/nosuchdir`` took 1.97 s (torch first) while ``resume
    runs/nosuchdir`` took 0.17 s. A refusal may take at most 1 s more than ``--version``: importing
    torch and gymnasium takes 2 s and more here, so the margin is generous on a busy machine."""
    base = _seconds(["--version"])
    for argv in (["evaluate", "runs/nosuchdir"], ["record", "--pretrained", "--out", "x.avi"],
                 ["evaluate", "--pretrained", "--agent", "3"]):
        assert _seconds(argv) < base + 1.0, f"{argv} took over 1 s more than --version ({base:.2f} s)"
