"""What a training run is: one typed, validated, serialisable :class:`Config` per agent.

Split by reason to change: :mod:`.schema` (every key: type, default, help, valid values, shared;
the rules that take two keys or a population), :mod:`.checks` (coercion, each key's range),
:mod:`.reading` (presets, YAML files, ``--set``, layering) and :mod:`.explaining` (``lunar-dqn
config explain``). Import from here.
"""

from lunar_dqn.config.explaining import explain, regime, unused_keys
from lunar_dqn.config.reading import (
    check_keys,
    layer_values,
    make_config,
    make_configs,
    parse_overrides,
    parse_yaml,
    preset_description,
    preset_names,
    read_yaml,
)
from lunar_dqn.config.schema import (
    COMPILE_MODES,
    DEVICES,
    EPSILON_SCHEDULES,
    ID_NEUTRAL,
    LEARNING_RATE_SCHEDULES,
    LOSSES,
    REPLAY_KEYS,
    REPLAYS,
    SHARED_FIELDS,
    SOLVE_KEYS,
    TRUNCATIONS,
    Config,
    check_population,
)
from lunar_dqn.errors import ConfigError

__all__ = ["COMPILE_MODES", "DEVICES", "EPSILON_SCHEDULES", "ID_NEUTRAL", "LEARNING_RATE_SCHEDULES", "LOSSES",
           "REPLAYS", "REPLAY_KEYS", "SHARED_FIELDS", "SOLVE_KEYS", "TRUNCATIONS", "Config", "ConfigError",
           "check_keys", "check_population", "explain", "layer_values", "make_config", "make_configs",
           "parse_overrides", "parse_yaml", "preset_description", "preset_names", "read_yaml", "regime",
           "unused_keys"]
