"""Every refusal that ``cli.py`` and the config make, tried by one table (issue 30): each case must
exit 2 with one line on stderr naming what is wrong, print nothing on stdout, show no traceback and
leave the folder it ran in as it was (no run directory, no file touched).

The config's value checks are tried for every key that has a range (both ends where it has two),
each type check once per kind of type, every config-file refusal, every refusal of ``train``,
``evaluate``, ``record``, ``watch``, ``resume`` and ``config``, and the options of ``experiment``,
``reproduce`` and ``tune``; a guard test fails when the config gains a key that no case here names.
The config's refusals that the CLI cannot reach are tried through the API."""

from __future__ import annotations

import re
from dataclasses import fields
from pathlib import Path

import pytest
import yaml
from conftest import run_cli

from lunar_dqn.config import Config, check_population, make_config, make_configs, parse_overrides
from lunar_dqn.errors import ConfigError

# (key, value as typed after --set key=, fragment of the error line): the value checks of
# Config.validate, one or two per key
VALUES = [
    ("env_id", "''", "env_id"), ("hidden_sizes", "[64, 0]", "hidden_sizes"), ("learning_rate", "1.0", "learning_rate"),
    ("learning_rate", "0", "learning_rate"), ("adam_betas", "[0.9]", "adam_betas"),
    ("adam_betas", "[1.0, 0.9]", "adam_betas"), ("learning_rate_schedule", "step", "learning_rate_schedule"),
    ("learning_rate_floor", "0", "learning_rate_floor"), ("learning_rate_floor", "1.5", "learning_rate_floor"),
    ("eval_average", "1.0", "eval_average"), ("eval_average", "-0.1", "eval_average"), ("adam_eps", "0", "adam_eps"),
    ("gamma", "-0.1", "gamma"), ("gamma", "1.01", "gamma"), ("epsilon_schedule", "exp", "epsilon_schedule"),
    ("epsilon_start", "1.5", "epsilon_start"), ("epsilon_min", "-0.1", "epsilon_min"),
    ("eval_epsilon", "2", "eval_epsilon"), ("epsilon_decay", "0", "epsilon_decay"),
    ("epsilon_decay", "1.5", "epsilon_decay"), ("epsilon_fraction", "0", "epsilon_fraction"),
    ("epsilon_fraction", "1.5", "epsilon_fraction"), ("memory_size", "0", "memory_size"),
    ("epsilon_steps", "0", "epsilon_steps"), ("epsilon_steps", "2.5", "epsilon_steps"),
    ("confirm_episodes", "0", "confirm_episodes"), ("confirm_margin", "-5", "confirm_margin"),
    ("stop_when_solved", "maybe", "stop_when_solved"),
    ("solve_threshold", "high", "solve_threshold"), ("ship_first_solved", "2", "ship_first_solved"),
    ("batch_size", "0", "batch_size"), ("train_every", "0", "train_every"),
    ("gradient_steps", "0", "gradient_steps"), ("n_step", "0", "n_step"), ("n_step", "101", "n_step"),
    ("replay", "ranked", "replay"), ("priority_alpha", "1.5", "priority_alpha"),
    ("priority_beta", "-0.1", "priority_beta"),
    ("priority_eps", "0", "priority_eps"),
    ("target_update", "-1", "target_update"), ("target_tau", "0", "target_tau"), ("target_tau", "1.5", "target_tau"),
    ("loss", "l1", "loss"), ("divergence_loss", "0", "divergence_loss"), ("max_grad_norm", "-1", "max_grad_norm"),
    ("truncation", "drop", "truncation"), ("env_steps", "0", "env_steps"),
    ("eval_every", "-1", "eval_every"), ("checkpoint_every", "-1", "checkpoint_every"),
    ("eval_episodes", "0", "eval_episodes"), ("test_trials", "0", "test_trials"),
    ("test_episodes", "0", "test_episodes"), ("video_every", "0", "video_every"), ("device", "tpu", "device"),
    ("compile", "maybe", "compile"), ("seed", "-1", "seed"), ("stop_mean_reward", "abc", "stop_mean_reward"),
    # types: an integer, a finite number, true/false, a mapping, a list of numbers
    ("seed", "1.5", "an integer"), ("gamma", ".inf", "a finite number"), ("learning_rate", "nan", "a finite number"),
    ("dueling", "maybe", "true or false"), ("layer_norm", "1", "true or false"), ("keep_best", "[]", "true or false"),
    ("capture_video", "yes please", "true or false"), ("double_dqn", "{}", "true or false"),
    ("env_kwargs", "[1, 2]", "a mapping"), ("hidden_sizes", "[]", "a list of ints"),
    # keys of versions that have them
    *([("num_envs", "0", "num_envs"), ("num_envs", "257", "num_envs")] if "num_envs" in Config.__dataclass_fields__
      else []),
]
# refusals that take two values together
PAIRS = [
    ("epsilon_above_start", ["epsilon_start=0.1", "epsilon_min=0.2"], "at most epsilon_start"),
    ("ship_first_without_a_solve_stop", ["stop_when_solved=false", "ship_first_solved=true"],
     "set stop_when_solved: true"),
    ("learning_starts_below_batch", ["batch_size=64", "learning_starts=10"], "at least batch_size"),
    ("batch_above_memory", ["memory_size=50", "batch_size=64", "learning_starts=64"], "between 1 and memory_size"),
    ("no_budget", ["episodes=null", "env_steps=null"], "exactly one budget"),
    ("two_budgets", ["episodes=5", "env_steps=5"], "exactly one budget"),
    ("zero_episodes", ["env_steps=null", "episodes=0"], "episodes=0 is invalid"),
]
# before a train case's own arguments (which win): a budget so small that a refusal dropped by a
# fault trains for a second, not for minutes, and the case fails fast
QUICK = ["--set", "env_steps=40", "--set", "learning_starts=32", "--set", "batch_size=32", "--set", "eval_every=0",
         "--set", "test_trials=1", "--set", "test_episodes=1", "--set", "hidden_sizes=[8]"]
SMALL = dict(env_steps=40, learning_starts=32, batch_size=32, eval_every=0, test_trials=1, test_episodes=1,
             hidden_sizes=[8])  # the same, for the agents of a population file
FEW = ["--trials", "1", "--episodes", "1"]  # evaluate's, likewise
CHECKED_ELSEWHERE = {"env_kwargs": "the env's own keyword checks (test_cli.py: unknown_env_kwarg, gravity)"}


def test_every_config_key_has_a_refusal_here():
    named = {key for key, _, _ in VALUES} | {item.split("=")[0] for _, items, _ in PAIRS for item in items}
    missing = [f.name for f in fields(Config) if f.name not in named and f.name not in CHECKED_ELSEWHERE]
    assert not missing, f"config keys no refusal case tries: {missing}"


def _population(path: Path, *agents: dict) -> None:
    path.write_text(yaml.safe_dump({"agents": [make_config(overrides={**SMALL, **a}).to_dict() for a in agents]}))


def _run_dir(path: Path, checkpoint: bool = False) -> None:
    from lunar_dqn.io import rundir

    path.mkdir()
    rundir.save_configs(path, [make_config()])
    if checkpoint:
        (path / "checkpoint").mkdir()


# (id, arguments, setup(folder) or None, fragment of the error line)
CASES = [case if isinstance(case, type(pytest.param())) else pytest.param(*case, id=case[0]) for case in [
    *[(f"set_{key}={value}", ["train", "--set", f"{key}={value}"], None, fragment) for key, value, fragment in VALUES],
    *[(name, ["train", *[a for item in items for a in ("--set", item)]], None, fragment)
      for name, items, fragment in PAIRS],
    # config files
    ("config_is_a_directory", ["train", "--config", "d"], lambda d: (d / "d").mkdir(), "is a directory"),
    ("config_is_a_run_directory", ["train", "--config", "r"], lambda d: _run_dir(d / "r"), "r/config.yaml"),
    ("config_not_text", ["train", "--config", "b.yaml"], lambda d: (d / "b.yaml").write_bytes(b"\xff\xfe\x00gamma"),
     "cannot read config file"),
    ("config_no_agents", ["train", "--config", "a.yaml"], lambda d: (d / "a.yaml").write_text("agents: []\n"),
     "has no agents"),
    ("config_agents_not_mappings", ["train", "--config", "a.yaml"],
     lambda d: (d / "a.yaml").write_text("agents: [1, 2]\n"), "has no agents"),
    ("config_a_number", ["train", "--config", "n.yaml"], lambda d: (d / "n.yaml").write_text("3\n"),
     "must hold a mapping"),
    ("config_unknown_key", ["train", "--config", "k.yaml"], lambda d: (d / "k.yaml").write_text("gama: 0.9\n"),
     "did you mean 'gamma'"),
    ("preset_and_config", ["train", "--preset", "paper", "--config", "c.yaml"],
     lambda d: (d / "c.yaml").write_text(yaml.safe_dump(SMALL)), "not allowed with argument"),
    ("population_not_sharing_shapes", ["train", "--config", "p.yaml"],
     lambda d: _population(d / "p.yaml", {"seed": 0}, {"seed": 1, "hidden_sizes": [64]}), "must share hidden_sizes"),
    ("population_mixed_budgets", ["train", "--config", "p.yaml"],
     lambda d: _population(d / "p.yaml", {"seed": 0}, {"seed": 1, "episodes": 1, "env_steps": None}),
     "all budget in episodes or all in env_steps"),
    ("population_and_seeds", ["train", "--config", "p.yaml", "--seeds", "2"],
     lambda d: _population(d / "p.yaml", {"seed": 0}, {"seed": 1}), "drop --seeds"),
    ("population_and_seed", ["train", "--config", "p.yaml", "--seed", "4"],
     lambda d: _population(d / "p.yaml", {"seed": 0}, {"seed": 1}), "same one"),
    ("config_explain_unknown_key", ["config", "explain", "gama"], None, "did you mean gamma"),
    ("config_show_bad_value", ["config", "show", "--set", "gamma=2"], None, "gamma"),
    # train's own options
    ("train_zero_seeds", ["train", "--seeds", "0"], None, "--seeds 0"),
    ("train_zero_workers", ["train", "--seeds", "2", "--workers", "0"], None, "--workers 0"),
    ("train_negative_seed", ["train", "--seed", "-3"], None, "seed=-3"),
    ("train_zero_test_trials", ["train", "--test-trials", "0"], None, "test_trials"),
    ("train_zero_test_episodes", ["train", "--test-episodes", "0"], None, "test_episodes"),
    ("train_zero_video_every", ["train", "--video-every", "0"], None, "video_every"),
    ("train_bad_device", ["train", "--device", "tpu"], None, "device"),
    ("set_malformed", ["train", "--set", "=3"], None, "malformed"),
    ("set_bad_yaml", ["train", "--set", "hidden_sizes=[1,"], None, "not valid YAML"),
    # evaluate, record, watch: a model and their numbers
    ("evaluate_no_model", ["evaluate"], None, "one of them"),
    ("evaluate_model_and_pretrained", ["evaluate", "m.safetensors", "--pretrained", *FEW], None, "one of them"),
    ("evaluate_zero_trials", ["evaluate", "--pretrained", "--trials", "0", "--episodes", "1"], None, "--trials 0"),
    ("evaluate_zero_episodes", ["evaluate", "--pretrained", "--episodes", "0", "--trials", "1"], None, "--episodes 0"),
    ("evaluate_epsilon_above_1", ["evaluate", "--pretrained", "--epsilon", "1.5", *FEW], None, "--epsilon 1.5"),
    ("evaluate_negative_epsilon", ["evaluate", "--pretrained", "--epsilon", "-0.1", *FEW], None, "--epsilon -0.1"),
    ("evaluate_negative_seed", ["evaluate", "--pretrained", "--seed", "-1", *FEW], None, "--seed -1"),
    ("evaluate_missing_agent", ["evaluate", "--pretrained", "--agent", "1", *FEW], None, "agent 1 does not exist"),
    ("evaluate_missing_model", ["evaluate", "nothing.safetensors", *FEW], None, "does not exist"),
    ("evaluate_missing_run", ["evaluate", "runs/nonexistent", *FEW], None, "give a run directory"),
    ("evaluate_plain_folder", ["evaluate", "d", *FEW], lambda d: (d / "d").mkdir(), "not a run directory"),
    ("evaluate_unfinished_run", ["evaluate", "r", *FEW], lambda d: _run_dir(d / "r"), "has not finished"),
    ("evaluate_a_runs_config", ["evaluate", "r/config.yaml"],
     lambda d: (_run_dir(d / "r"), (d / "r" / "model.safetensors").write_bytes(b"x")), "pass the run directory"),
    ("record_no_model", ["record", "--out", "x.gif"], None, "one of them"),
    ("record_unknown_format", ["record", "--pretrained", "--out", "x.avi"], None, "unknown video format"),
    ("record_no_folder", ["record", "--pretrained", "--out", "no/x.gif"], None, "does not exist"),
    ("record_exists", ["record", "--pretrained", "--out", "x.gif"], lambda d: (d / "x.gif").write_bytes(b"keep"),
     "--force"),
    ("record_zero_episodes", ["record", "--pretrained", "--out", "x.gif", "--episodes", "0"], None, "at least 1"),
    ("record_zero_fps", ["record", "--pretrained", "--out", "x.mp4", "--fps", "0"], None, "at least 1"),
    ("record_gif_too_fast", ["record", "--pretrained", "--out", "x.gif", "--fps", "60"], None, "too fast"),
    ("record_bad_epsilon", ["record", "--pretrained", "--out", "x.gif", "--epsilon", "2"], None, "epsilon"),
    ("record_missing_agent", ["record", "--pretrained", "--out", "x.gif", "--agent", "3"], None, "agent 3"),
    ("watch_no_model", ["watch"], None, "one of them"),
    # resume
    ("resume_missing", ["resume", "nowhere"], None, "holds no run"),
    ("resume_not_a_run", ["resume", "d"], lambda d: (d / "d").mkdir(), "holds no run"),
    ("resume_no_checkpoint", ["resume", "r"], lambda d: _run_dir(d / "r"), "has no checkpoint"),
    ("resume_corrupt_config", ["resume", "r"],
     lambda d: ((d / "r").mkdir(), (d / "r" / "config.yaml").write_text("agents: {a: 1}\n")), "may be corrupt"),
    # experiment, reproduce, tune: the options of their own
    ("experiment_zero_population", ["experiment", "run", "gamma", "--out", "x", "--population-size", "0",
                                    "--no-progress"], None, "--population-size 0"),
    ("experiment_zero_workers", ["experiment", "run", "gamma", "--out", "x", "--workers", "0", "--no-progress"], None,
     "--workers 0"),
    ("experiment_zero_seeds", ["experiment", "run", "gamma", "--out", "x", "--seeds", "0", "--no-progress"], None,
     "--seeds 0"),
    ("experiment_seed_set", ["experiment", "run", "gamma", "--out", "x", "--set", "seed=3", "--no-progress"], None,
     "use --seeds N"),
    ("experiment_varied_key_set", ["experiment", "plan", "gamma", "--set", "gamma=0.5"], None, "varies gamma"),
    ("experiment_bad_value", ["experiment", "plan", "gamma", "--set", "batch_size=0"], None, "batch_size"),
    ("experiment_unknown_spec", ["experiment", "plan", "nope"], None, "no experiment 'nope'"),
    ("experiment_report_nothing", ["experiment", "report", "nowhere"], None, "holds no experiment"),
    ("experiment_variant_seeds_unknown", ["experiment", "run", "learning_rate", "--out", "x", "--variant-seeds",
                                          "0.0005=5", "--no-progress"], None, "no variant '0.0005'"),
    ("experiment_variant_seeds_malformed", ["experiment", "plan", "gamma", "--variant-seeds", "0.99"], None,
     "write LABEL=N"),
    ("experiment_variant_seeds_zero", ["experiment", "plan", "gamma", "--variant-seeds", "0.99=0"], None,
     "0.99=0 is invalid"),
    ("reproduce_variant_seeds_many", ["reproduce", "--out", "x", "--variant-seeds", "0.99=3", "--no-progress"], None,
     "needs a single experiment"),
    ("reproduce_no_experiment", ["reproduce", "--out", "x", "--experiments", ",", "--no-progress"], None,
     "names no experiment"),
    ("reproduce_unknown_experiment", ["reproduce", "--out", "x", "--experiments", "nope", "--no-progress"], None,
     "no experiment 'nope'"),
    ("tune_unknown_spec", ["tune", "run", "nope.yaml", "--out", "x"], None, "nope.yaml"),
    # usage
    ("unknown_command", ["trian"], None, "did you mean 'train'"),
    ("unknown_option", ["train", "--gamma", "0.9"], None, "--set gamma=0.9"),
    ("missing_value", ["evaluate", "--pretrained", "--trials"], None, "expected one argument"),
    ("not_a_number", ["evaluate", "--pretrained", "--trials", "x"], None, "invalid int value"),
]]


def _snapshot(folder: Path) -> dict[str, tuple[int, bytes]]:
    return {str(p.relative_to(folder)): (p.stat().st_mtime_ns, p.read_bytes() if p.is_file() else b"")
            for p in sorted(folder.rglob("*"))}


@pytest.mark.parametrize(("case", "args", "setup", "fragment"), CASES)
def test_every_refusal_is_one_line_exit_2_and_writes_nothing(tmp_path: Path, monkeypatch, case: str, args: list[str],
                                                             setup, fragment: str):
    monkeypatch.delenv("DISPLAY", raising=False)
    if setup is not None:
        setup(tmp_path)
    before = _snapshot(tmp_path)
    quick = QUICK if args[0] == "train" and "--config" not in args and "--preset" not in args else []
    extra = ["--no-progress"] if args[0] in ("train", "resume") else []  # record and evaluate: with their bars
    proc = run_cli(args[0], *quick, *args[1:], *extra, cwd=tmp_path)
    both = proc.stdout + proc.stderr
    assert proc.returncode == 2, both
    assert "Traceback" not in both, both
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and "error:" in lines[0], lines
    assert fragment in lines[0], f"{fragment!r} not in {lines[0]!r}"
    assert proc.stdout.strip() == "", proc.stdout
    assert _snapshot(tmp_path) == before, "a refusal wrote or touched files"


# the config's refusals the CLI cannot reach (argparse or the CLI's own check comes first): through the API
API = [
    ("preset_and_config", lambda d: make_configs("paper", _file(d, {"gamma": 0.9})), "not both"),
    ("make_config_of_a_population", lambda d: make_config(config_file=_pop(d)), "use lunar_dqn.make_configs"),
    ("empty_population", lambda d: check_population([]), "at least one agent"),
    ("from_dict_not_a_mapping", lambda d: Config.from_dict([1, 2]), "must be a mapping"),
    ("set_unknown_key", lambda d: make_config(overrides=parse_overrides(["gama=0.9"])), "did you mean 'gamma'"),
]


def _file(folder: Path, values: dict) -> Path:
    (folder / "c.yaml").write_text(yaml.safe_dump(values))
    return folder / "c.yaml"


def _pop(folder: Path) -> Path:
    _population(folder / "p.yaml", {"seed": 0}, {"seed": 1})
    return folder / "p.yaml"


@pytest.mark.parametrize(("case", "call", "fragment"), [pytest.param(*c, id=c[0]) for c in API])
def test_every_config_refusal_the_cli_cannot_reach_is_one_clear_line(tmp_path: Path, case: str, call, fragment: str):
    with pytest.raises(ConfigError, match=re.escape(fragment)) as err:
        call(tmp_path)
    assert "\n" not in str(err.value)
