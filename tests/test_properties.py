"""The config's ranges, searched (Hypothesis, derandomized: see conftest): any value outside a
key's range is refused with one line naming that key, any value inside is accepted, and the
config it builds round-trips through a YAML file and through ``--set`` text; the CLI ends every
invalid input with exit 2 and writes nothing; any experiment spec parses or is refused in one line."""

from __future__ import annotations

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lunar_dqn.cli import main
from lunar_dqn.config import make_config, parse_overrides
from lunar_dqn.errors import ConfigError

FINITE = dict(allow_nan=False, allow_infinity=False)


def _or_ends(values, *ends):
    """``values``, and each of ``ends`` often (a boundary is where a range check goes wrong)."""
    return st.one_of(st.sampled_from(ends), values) if ends else values


def _unit(lo_open: bool, hi_open: bool):
    """(inside, outside) of an interval within [0, 1], its ends open or closed."""
    inside = _or_ends(st.floats(0.0, 1.0, exclude_min=lo_open, exclude_max=hi_open),
                      *[end for end, is_open in ((0.0, lo_open), (1.0, hi_open)) if not is_open])
    below = st.floats(max_value=0.0, exclude_max=not lo_open, **FINITE)
    above = st.floats(min_value=1.0, exclude_min=not hi_open, **FINITE)
    return inside, _or_ends(st.one_of(below, above), *[end for end, is_open in ((0.0, lo_open), (1.0, hi_open))
                                                       if is_open])


def _between(low: int, high: int):
    return (_or_ends(st.integers(low, high), low, high),
            _or_ends(st.one_of(st.integers(-10**6, low - 1), st.integers(high + 1, 10**8)), low - 1, high + 1))


def _at_least(low: int, high: int = 10**9):
    return _or_ends(st.integers(low, high), low), _or_ends(st.integers(-10**9, low - 1), low - 1)


def _choice(*words: str):
    return st.sampled_from(words), st.text(max_size=8).filter(
        lambda w: w not in words and w.strip().lower() not in ("on", "off", "auto", "true", "false", "yes", "no"))


POSITIVE = (st.floats(min_value=0.0, exclude_min=True, **FINITE), _or_ends(st.floats(max_value=0.0, **FINITE), 0.0))
NON_NEGATIVE_FLOAT = (_or_ends(st.floats(min_value=0.0, **FINITE), 0.0),
                      st.floats(max_value=0.0, exclude_max=True, **FINITE))

# key -> (values inside its range, values outside it): what docs/configuration.md and
# `lunar-dqn config explain` say each key takes; the defaults fix the keys a range depends on
# (memory_size 50,000, learning_starts 1,000, batch_size 64, epsilon_start 1)
RANGES = {
    "learning_rate": _unit(True, True), "learning_rate_floor": _unit(True, False), "eval_average": _unit(False, True),
    "adam_eps": _unit(True, True), "gamma": _unit(False, False), "epsilon_min": _unit(False, False),
    "epsilon_start": _unit(False, False), "eval_epsilon": _unit(False, False),
    "epsilon_decay": _unit(True, False), "epsilon_fraction": _unit(True, False),
    "priority_alpha": _unit(False, False), "priority_beta": _unit(False, False), "target_tau": _unit(True, False),
    "priority_eps": POSITIVE, "divergence_loss": POSITIVE, "max_grad_norm": NON_NEGATIVE_FLOAT,
    "num_envs": _between(1, 256), "memory_size": (st.integers(64, 10**8), _or_ends(st.integers(-10**6, 0), 0)),
    "batch_size": (_or_ends(st.integers(1, 1000), 1, 1000), _between(1, 50_000)[1]),
    "learning_starts": _at_least(64), "train_every": _at_least(1), "gradient_steps": _at_least(1),
    "n_step": _between(1, 100),
    "target_update": _at_least(0), "env_steps": _at_least(1), "episodes": _at_least(1), "eval_every": _at_least(0),
    "checkpoint_every": _at_least(0), "eval_episodes": _at_least(1), "test_trials": _at_least(1),
    "test_episodes": _at_least(1), "video_every": _at_least(1), "seed": _at_least(0),
    "epsilon_steps": _at_least(1), "confirm_episodes": _at_least(1), "confirm_margin": NON_NEGATIVE_FLOAT,
    "hidden_sizes": (st.lists(st.integers(1, 4096), min_size=1, max_size=4),
                     st.lists(st.integers(-100, 0), min_size=1, max_size=3).map(lambda bad: [8, *bad])),
    "adam_betas": (st.lists(st.floats(0.0, 1.0, exclude_max=True), min_size=2, max_size=2),
                   st.tuples(st.floats(1.0, 10.0), st.floats(0.0, 0.99)).map(list)),
    "epsilon_schedule": _choice("per_episode", "per_step", "linear"),
    "learning_rate_schedule": _choice("constant", "linear", "cosine"), "loss": _choice("mse", "huber"),
    "truncation": _choice("bootstrap", "terminal"), "replay": _choice("uniform", "prioritized"),
    "device": _choice("auto", "cpu", "cuda"), "compile": _choice("auto", "on", "off"),
}
# a range that depends on another key: the other key at a value that leaves this one's range whole
WITH = {"epsilon_min": {"epsilon_start": 1.0}, "epsilon_start": {"epsilon_min": 0.0},
        "memory_size": {"batch_size": 64}, "env_steps": {"episodes": None}, "episodes": {"env_steps": None}}
KEYS = sorted(RANGES)


@pytest.mark.parametrize("key", KEYS)
@settings(max_examples=20, deadline=None)
@given(data=st.data())
def test_any_value_outside_a_keys_range_is_refused_in_one_line_naming_the_key(data, key):
    value = data.draw(RANGES[key][1], label="outside")
    with pytest.raises(ConfigError) as refused:
        make_config("default", overrides={**WITH.get(key, {}), key: value})
    message = str(refused.value)
    assert message.startswith(f"{key}=") and "\n" not in message, message


@pytest.mark.parametrize("key", KEYS)
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_value_inside_a_keys_range_is_accepted_and_round_trips_through_yaml_and_set(data, key, tmp_path):
    value = data.draw(RANGES[key][0], label="inside")
    config = make_config("default", overrides={**WITH.get(key, {}), key: value})
    assert config.to_dict()[key] == value
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(config.to_dict()))
    assert make_config(config_file=path) == config  # the file a run saves gives the same config back
    text = [f"{k}={yaml.safe_dump(v, default_flow_style=True).strip().removesuffix('...').strip()}"
            for k, v in {**WITH.get(key, {}), key: value}.items()]
    assert make_config("default", overrides=parse_overrides(text)) == config  # and so does --set as typed


def test_the_ranges_cover_every_numeric_and_categorical_key():
    """A key added to the config without a range here is a key whose refusals no one searched."""
    from lunar_dqn.config import Config

    free = {"env_id", "env_kwargs", "layer_norm", "dueling", "double_dqn", "keep_best", "capture_video",
            "stop_mean_reward", "stop_when_solved", "ship_first_solved",
            "solve_threshold"}  # strings and mappings, booleans, any finite number or null
    assert set(Config().to_dict()) - free == set(RANGES)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(args=st.lists(st.sampled_from(["--set", "gamma=2", "--seeds", "-1", "x", "--preset", "nope",
                                      "--config", "missing.yaml", "--device", "tpu", "batch_size=0", "--seed",
                                      "-3", "env_id=Nope-v0"]), min_size=1, max_size=6))
def test_cli_bad_arguments_exit_2_without_writing(args, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        code = main(["train", "--no-progress", *args])
    except SystemExit as exc:  # argparse's own exit for unparseable arguments
        code = exc.code
    err = capsys.readouterr().err
    if code == 0:  # cannot happen: every token above is invalid or incomplete on its own
        raise AssertionError(f"{args} trained")
    assert code == 2, (args, code, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "runs").exists() and not any(tmp_path.iterdir())


VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12), st.lists(st.integers(-5, 600), max_size=4), st.lists(st.floats(-2, 2), max_size=3),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
)
SPEC_KEYS = ["name", "title", "preset", "config", "overrides", "variants", "axes", "seeds", "cumulative",
             "findings", "figures", "bogus"]


@settings(max_examples=200, deadline=None)
@given(doc=st.dictionaries(st.sampled_from(SPEC_KEYS), st.one_of(
    VALUES, st.lists(st.dictionaries(st.sampled_from(["label", "set", "x"]), VALUES, max_size=2), max_size=3),
    st.dictionaries(st.sampled_from(KEYS[:6] + ["nope"]), st.lists(VALUES, max_size=3), max_size=2)), max_size=5))
def test_any_experiment_spec_parses_or_fails_cleanly(doc):
    from lunar_dqn.apps.experiments.specs import parse_spec

    try:
        spec = parse_spec(doc, "prop", None)
        spec.expand(seeds=1)
    except ConfigError as exc:
        assert str(exc) and "\n" not in str(exc)
