"""Config: presets, validation with actionable messages, files and --set overrides."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from lunar_dqn.config import Config, check_population, make_config, parse_overrides, preset_names
from lunar_dqn.errors import ConfigError


def test_presets_ship_default_and_paper():
    assert {"default", "paper", "strong"} <= set(preset_names())


# the default of before issue 44, which strong pins (its file's first keys) now that the
# default is the fast regime
OLD_DEFAULT = {"num_envs": 1, "hidden_sizes": [256, 128], "layer_norm": False, "dueling": False, "train_every": 4,
               "gradient_steps": 4, "n_step": 3, "target_update": 500, "epsilon_steps": None, "eval_average": 0.0,
               "stop_when_solved": False, "confirm_margin": 0.0}


def test_strong_is_the_old_default_with_the_changes_its_file_names():
    strong, default = make_config("strong").to_dict(), make_config("default").to_dict()
    changed = {key for key in strong if strong[key] != default[key]}
    assert changed == {"env_steps", "learning_rate", "epsilon_min", "memory_size", "eval_every", "eval_episodes",
                       *OLD_DEFAULT} - {k for k, v in OLD_DEFAULT.items() if v == default[k]}
    assert {key: strong[key] for key in OLD_DEFAULT} == OLD_DEFAULT
    assert strong["env_steps"] == 400_000 and strong["learning_rate"] == 5e-4


def test_the_default_is_the_fast_regime_made_to_stop_once_landed_and_fast_is_its_alias():
    """The default is tune_envs' trial 18 (docs/tuning/tune_envs/best.yaml), with averaged
    evaluation weights, ε over 16k env steps and a stop at a confirmed solve (issue 44); the
    ``fast`` preset is an alias of it."""
    assert make_config("fast") == make_config("default")
    default = make_config("default").to_dict()
    best = yaml.safe_load((Path(__file__).parent.parent / "docs" / "tuning" / "tune_envs" / "best.yaml").read_text())
    trial = ("num_envs", "train_every", "gradient_steps", "hidden_sizes", "layer_norm", "dueling", "n_step",
             "learning_rate", "target_update")
    assert {key: default[key] for key in trial} == {key: best[key] for key in trial}
    assert (default["eval_average"], default["epsilon_steps"], default["stop_when_solved"]) == (0.002, 16_000, True)
    assert default["env_steps"] == 200_000 and default["confirm_episodes"] == 100 and default["confirm_margin"] == 20


def test_paper_preset_follows_the_papers_code():
    c = make_config("paper")
    assert c.hidden_sizes == (256, 128)
    assert (c.learning_rate, c.adam_betas, c.adam_eps) == (1e-4, (0.9, 0.98), 1e-8)
    assert (c.gamma, c.epsilon_start, c.epsilon_decay, c.epsilon_min) == (0.99, 1.0, 0.998, 0.0)
    assert c.epsilon_schedule == "per_episode"
    assert (c.memory_size, c.batch_size, c.learning_starts) == (65536, 32, 64)
    assert (c.train_every, c.gradient_steps) == (1, 1)
    assert c.target_update == 0 and not c.double_dqn and c.loss == "mse" and c.max_grad_norm == 0
    assert c.truncation == "terminal"
    assert c.budget == ("episodes", 2000)
    assert (c.test_trials, c.test_episodes, c.eval_epsilon) == (10, 100, 0.0)


def test_default_preset_is_the_dataclass_defaults():
    assert make_config("default") == Config()
    c = Config()
    assert c.target_update > 0 and c.double_dqn and c.loss == "huber" and c.truncation == "bootstrap"


@pytest.mark.parametrize("overrides, fragment", [
    ({"gamma": 1.5}, "gamma=1.5 is invalid"),
    ({"learning_rate": -1e-3}, "learning_rate"),
    ({"batch_size": 100, "memory_size": 50}, "batch_size=100"),
    ({"gama": 0.9}, "did you mean 'gamma'"),
    ({"double_dqn": "yes"}, "expected true or false"),
    ({"hidden_sizes": "abc"}, "hidden_sizes"),
    ({"hidden_sizes": [64, 0]}, "hidden_sizes"),
    ({"memory_size": 2.5}, "expected an integer"),
    ({"loss": "l1"}, "one of mse, huber"),
    ({"epsilon_schedule": "cosine"}, "per_episode"),
    ({"epsilon_min": 0.5, "epsilon_start": 0.1}, "at most epsilon_start"),
    ({"episodes": 10, "env_steps": 10}, "exactly one budget"),
    ({"learning_starts": 10}, "at least batch_size"),
    ({"truncation": "ignore"}, "bootstrap"),
    ({"device": "tpu"}, "device"),
    ({"env_kwargs": [1, 2]}, "env_kwargs"),
    ({"gamma": float("nan")}, "finite"),
])
def test_bad_values_name_the_key_and_the_fix(overrides, fragment):
    with pytest.raises(ConfigError, match=None) as info:
        make_config("default", overrides=overrides)
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


def test_yaml_strings_that_are_numbers_are_accepted():
    # PyYAML reads `1e-4` (no dot) as a string; a user means the number
    assert make_config(overrides={"learning_rate": "1e-4"}).learning_rate == 1e-4
    assert make_config(overrides={"memory_size": "1e4"}).memory_size == 10_000


def test_a_budget_in_episodes_replaces_the_default_budget_in_steps():
    assert make_config(overrides={"episodes": 50}).budget == ("episodes", 50)
    assert make_config("paper", overrides={"env_steps": 5000}).budget == ("env_steps", 5000)


def test_parse_overrides_parses_yaml_values():
    assert parse_overrides(["gamma=0.9", "hidden_sizes=[64, 32]", "double_dqn=false", "env_kwargs={gravity: -5}"]) == {
        "gamma": 0.9, "hidden_sizes": [64, 32], "double_dqn": False, "env_kwargs": {"gravity": -5}}
    with pytest.raises(ConfigError, match="key=value"):
        parse_overrides(["gamma"])


def test_config_file_with_preset_and_overrides(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("preset: paper\ngamma: 0.95\n")
    c = make_config(config_file=path, overrides={"seed": 3})
    assert (c.gamma, c.seed, c.target_update) == (0.95, 3, 0)
    path.write_text("gamma: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        make_config(config_file=path)
    path.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        make_config(config_file=path)
    path.write_text("!!python/object/apply:os.system ['echo hi']\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        make_config(config_file=path)


def test_round_trip_through_dict():
    c = make_config("paper", overrides={"env_kwargs": {"gravity": -5.0}})
    assert Config.from_dict(c.to_dict()) == c


def test_population_must_share_shapes():
    a = Config()
    check_population([a, a.replace(seed=1, learning_rate=5e-4, gamma=0.9)])
    with pytest.raises(ConfigError, match="hidden_sizes"):
        check_population([a, a.replace(hidden_sizes=[128, 64])])


def test_a_populations_run_config_gives_every_agent(tmp_path):
    from lunar_dqn.config import make_configs
    from lunar_dqn.io import rundir

    agents = [make_config(overrides={"seed": s, "env_steps": 3000, "learning_rate": lr})
              for s, lr in ((4, 1e-3), (5, 5e-4))]
    rundir.save_configs(tmp_path, agents)
    path = tmp_path / "config.yaml"
    assert make_configs(config_file=path) == agents
    assert make_configs(config_file=path, overrides={"env_steps": 100}) == [a.replace(env_steps=100) for a in agents]
    with pytest.raises(ConfigError, match="population of 2 agents.*make_configs"):
        make_config(config_file=path)
    with pytest.raises(ConfigError, match="same one"):
        make_configs(config_file=path, overrides={"seed": 1})
    with pytest.raises(ConfigError, match=f"give {tmp_path / 'config.yaml'}"):
        make_configs(config_file=tmp_path)
    rundir.save_configs(tmp_path, agents[:1])
    assert make_config(config_file=path) == agents[0]


def test_a_yaml_error_names_the_line_it_is_on(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("gamma: 0.9\nhidden_sizes: [64, 64\n")      # the bracket opened on line 2 never closes
    with pytest.raises(ConfigError, match="at line 2 "):
        make_config(config_file=path)
    path.write_text("gamma: 0.9\nseed: 1\nloss: : huber\n")
    with pytest.raises(ConfigError, match="at line 3 "):
        make_config(config_file=path)


def test_preset_descriptions_make_no_unmeasured_time_claims():
    import re

    from lunar_dqn.config import preset_description

    for name in preset_names():
        text = preset_description(name)
        claims = re.findall(r"\b(?:about|in|under|within)\s+(?:a|an|one|\d+)\s*(?:s|sec\w*|min\w*|hours?|h)\b", text)
        assert not claims, f"{name}: {claims}: point to docs/benchmarks.md instead"


def test_config_explain_prints_each_keys_help_and_what_the_preset_does_not_use(
        capsys: pytest.CaptureFixture[str]):
    from dataclasses import fields

    from lunar_dqn.cli import main
    from lunar_dqn.config import Config, explain, make_config

    assert main(["config", "explain", "--preset", "default"]) == 0
    out = capsys.readouterr().out
    for f in fields(Config):
        assert f"\n{f.name}: " in f"\n{out}" and f"    {f.metadata['help']}\n" in out
    assert "epsilon_decay: 0.998  (not used: epsilon_schedule is linear)" in out
    assert "epsilon_steps: 16000\n" in out                                  # used by the linear schedule
    assert "epsilon_fraction: 0.15  (not used: epsilon_steps is set" in out
    assert main(["config", "explain", "epsilon_fraction", "--preset", "paper"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "epsilon_fraction: 0.15  (not used: epsilon_schedule is per_episode, not linear)",
        "    linear schedule: fraction of the budget over which ε falls to ε_min (when epsilon_steps is null)"]
    paper = {key: why for key, _, _, why in explain(make_config("paper")) if why}
    assert {"target_tau", "double_dqn", "env_steps", "epsilon_fraction"} <= set(paper)
    assert "epsilon_decay" not in paper and "episodes" not in paper
    linear = {key for key, _, _, why in explain(make_config("paper", overrides={"epsilon_schedule": "linear"})) if why}
    assert "epsilon_decay" in linear and "epsilon_fraction" not in linear
    assert main(["config", "explain", "epsilon_decy"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "did you mean epsilon_decay?" in err


# Every YAML the package reads refuses Python tags: safe_load builds no objects and runs no code.
# The tag would make a folder if it ran; the test checks that it did not, and that the refusal is
# the loader's own one-line error.
def _tagged(where) -> str:
    return f"!!python/object/apply:os.mkdir [{str(where)!r}]"


def _yaml_loaders():
    from lunar_dqn.apps.experiments import runner
    from lunar_dqn.apps.experiments.specs import load_spec
    from lunar_dqn.apps.tune import storage
    from lunar_dqn.apps.tune.spec import load_tune_spec
    from lunar_dqn.io import rundir

    def in_file(name: str, text: str, load):
        def call(folder, tag):
            (folder / name).write_text(text.format(tag=tag))
            return load(folder / name)
        return call

    return {
        "config file": (in_file("c.yaml", "gamma: {tag}\n", lambda p: make_config(config_file=p)), "not valid YAML"),
        "run config (train --config RUN/config.yaml)": (
            in_file("c.yaml", "agents:\n- gamma: {tag}\n", lambda p: make_config(config_file=p)), "not valid YAML"),
        "run directory": (in_file("config.yaml", "agents:\n- gamma: {tag}\n", lambda p: rundir.load_configs(p.parent)),
                          "not a lunar-dqn run config"),
        "experiment spec": (in_file("s.yaml", "preset: {tag}\n", load_spec), "not valid YAML"),
        "experiment manifest": (in_file("experiment.yaml", "experiments: {tag}\n",
                                        lambda p: runner.read_manifest(p.parent)), "not an experiment manifest"),
        "tuning spec": (in_file("t.yaml", "space: {tag}\n", load_tune_spec), "not valid YAML"),
        "tuning directory": (in_file("tune.yaml", "spec: {tag}\n", lambda p: storage.read_meta(p.parent)), "corrupt"),
        "--set": (lambda folder, tag: parse_overrides([f"gamma={tag}"]), "not valid YAML"),
    }


@pytest.mark.parametrize("loader", ["config file", "run config (train --config RUN/config.yaml)", "run directory",
                                    "experiment spec", "experiment manifest", "tuning spec", "tuning directory",
                                    "--set"])
def test_python_tags_are_refused_by_every_yaml_loader(loader: str, tmp_path):
    from lunar_dqn.errors import LunarDQNError

    load, message = _yaml_loaders()[loader]
    made = tmp_path / "made_by_the_tag"
    with pytest.raises(LunarDQNError, match=message) as refused:
        load(tmp_path, _tagged(made))
    assert "\n" not in str(refused.value)
    assert not made.exists()


@pytest.mark.parametrize(("command", "key"), [(["train", "--config"], "gamma"), (["experiment", "plan"], "preset"),
                                              (["tune", "run"], "space")])
def test_python_tags_in_a_file_given_on_the_command_line_are_one_line_exit_2(command: list[str], key: str,
                                                                           tmp_path):
    from conftest import run_cli

    made = tmp_path / "made_by_the_tag"
    path = tmp_path / "f.yaml"
    path.write_text(f"{key}: {_tagged(made)}\n")
    out = [] if command[0] == "experiment" else ["--out", str(tmp_path / "out")]
    proc = run_cli(*command, path, *out, cwd=tmp_path)
    assert proc.returncode == 2 and "not valid YAML" in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    assert not made.exists() and not (tmp_path / "out").exists()


def test_a_config_file_name_with_a_line_break_still_gives_a_one_line_error():
    """Found by the spec property test: a missing file named "\\n" broke the one-line rule."""
    with pytest.raises(ConfigError) as info:
        make_config(None, Path("no\nsuch.yaml"))
    assert "\n" not in str(info.value) and "no\\nsuch.yaml does not exist" in str(info.value)
