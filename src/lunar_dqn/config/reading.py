"""Where a config's values come from: the presets shipped in the package, YAML files (a config
file or a run's config.yaml of a population), ``--set`` overrides, and how their layers merge
into one :class:`Config` per agent."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from functools import reduce
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from lunar_dqn.config.checks import coerce
from lunar_dqn.config.schema import SAVED_BEFORE, Config, check_population
from lunar_dqn.errors import ConfigError


def preset_names() -> list[str]:
    """Names of the presets shipped in the package."""
    folder = resources.files("lunar_dqn") / "presets"
    return sorted(p.name.removesuffix(".yaml") for p in folder.iterdir() if p.name.endswith(".yaml"))


def preset_description(name: str) -> str:
    """The first sentence of a preset file's leading comment (it may wrap over several lines)."""
    text = (resources.files("lunar_dqn") / "presets" / f"{name}.yaml").read_text()
    words: list[str] = []
    for line in text.splitlines():
        if not line.startswith("#") or (words and line.lstrip("# ").startswith("-")):
            break
        words.append(line.lstrip("# ").strip())
        if words[-1].endswith("."):
            break
    return " ".join(words)


def _preset_values(name: str) -> dict[str, Any]:
    if name not in preset_names():
        raise ConfigError(f"unknown preset {name!r}; choose one of: {', '.join(preset_names())}")
    text = (resources.files("lunar_dqn") / "presets" / f"{name}.yaml").read_text()
    return parse_yaml(text, f"preset {name}") or {}


def parse_yaml(text: str, where: str, error: type[ConfigError] = ConfigError) -> Any:
    """``yaml.safe_load`` (no Python tags, no code) with a one-line ``error`` naming ``where``."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        # an unclosed bracket or quote is found where the text ends: name the line it opened on
        mark = getattr(exc, "context_mark", None) or getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None and "\n" in text.strip() else ""  # 0-based
        what = "; ".join(str(x) for x in (getattr(exc, "context", None), getattr(exc, "problem", None)) if x)
        detail = f" ({what})" if what else ""
        raise error(f"{where} is not valid YAML{at}{detail}; fix its syntax") from None


def read_yaml(path: Path, what: str, error: type[ConfigError] = ConfigError) -> Any:
    """The YAML document of the file ``path``, safely (:func:`parse_yaml`); ``what`` names it in the
    one-line ``error`` of a missing, unreadable or malformed file ("config file x.yaml"; a line
    break in a file's name is shown as ``\\n``, so the error stays one line)."""
    what = what.replace("\r", "\\r").replace("\n", "\\n")
    if not path.is_file():
        raise error(f"{what} does not exist; give the path to a YAML file")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"cannot read {what}: {exc}") from None
    return parse_yaml(text, what, error)


def check_keys(data: Any, what: str, keys: Sequence[str], error: type[ConfigError] = ConfigError) -> None:
    """``data`` is a mapping of only ``keys`` (a spec's top level), or a one-line ``error`` naming
    ``what`` ("spec gamma") and the valid keys."""
    if not isinstance(data, dict):
        raise error(f"{what} must be a mapping of key: value")
    for key in data:
        if key not in keys:
            raise error(f"{what}: unknown key {key!r}; valid keys: {', '.join(keys)}")


def _agent_values(path: str | Path) -> list[dict[str, Any]]:
    """Raw values per agent: one mapping from a YAML config file of key: value, or one per agent
    from a run's config.yaml (``agents: [...]``, as ``lunar-dqn train`` writes it)."""
    path = Path(path)
    if path.is_dir():
        hint = f"; for a run directory give {path / 'config.yaml'}" if (path / "config.yaml").is_file() else ""
        raise ConfigError(f"config file {path} is a directory{hint}")
    data = read_yaml(path, f"config file {path}")
    if data is None:
        return [{}]
    if isinstance(data, dict) and "agents" in data:
        agents = data["agents"]
        if not isinstance(agents, list) or not agents or not all(isinstance(a, dict) for a in agents):
            raise ConfigError(f"config file {path} has no agents: a run's config.yaml lists every agent's "
                              "config under agents:")
        return [{**SAVED_BEFORE, **a} for a in agents]  # a saved run: its keys mean what they meant
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path} must hold a mapping of key: value")
    return [data]


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["gamma=0.99", "hidden_sizes=[64,64]"]`` → mapping; values are parsed as YAML, then
    checked against their key's type here, so that an error quotes the text as typed
    (``--set seed=abc has the wrong type``) and a string key takes ``on``/``yes``/``1`` as written."""
    known = {f.name: f for f in fields(Config)}
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"--set {item!r} is malformed: write key=value, e.g. --set gamma=0.99")
        value = parse_yaml(text, f"--set {item!r}") if text.strip() else None
        if key in known:  # an unknown key is for from_dict to name
            coerced = coerce(key, known[key].type, value, text)
            value = coerced if isinstance(coerced, str) else value  # YAML's own types otherwise (lists, not tuples)
        out[key] = value
    return out


def make_config(preset: str | None = None, config_file: str | Path | None = None,
                overrides: dict[str, Any] | None = None) -> Config:
    """Resolve a config: defaults ← preset (or file) ← overrides, validated.

    Args:
        preset: name of a shipped preset (``lunar-dqn config presets``); ``default`` if neither
            this nor ``config_file`` is given.
        config_file: a YAML file of key: value (may name a ``preset:`` to start from), or a run's
            config.yaml of one agent (for a population's, use :func:`make_configs`).
        overrides: values that win over both, e.g. from ``--set``.
    """
    configs = make_configs(preset, config_file, overrides)
    if len(configs) > 1:
        raise ConfigError(f"config file {config_file} holds a population of {len(configs)} agents; "
                          "use lunar_dqn.make_configs, which returns one config per agent")
    return configs[0]


def make_configs(preset: str | None = None, config_file: str | Path | None = None,
                 overrides: dict[str, Any] | None = None) -> list[Config]:
    """Like :func:`make_config`, but one config per agent: a run's config.yaml gives its whole
    population (every agent, seeds included), so ``train(make_configs(config_file=RUN/config.yaml))``
    reruns that run; any other file or preset gives one. ``overrides`` apply to every agent."""
    if preset is not None and config_file is not None:
        raise ConfigError("give either --preset or --config, not both")
    overrides = dict(overrides or {})
    if config_file is None:
        return [Config.from_dict(reduce(layer_values, [_preset_values(preset or "default"), overrides], {}))]
    agents = _agent_values(config_file)
    if len(agents) > 1 and "seed" in overrides:
        raise ConfigError(f"config file {config_file} holds a population of {len(agents)} agents with their own "
                          "seeds; setting seed would give them all the same one: drop --seed/--set seed")
    configs = []
    for values in agents:
        values = dict(values)
        base = values.pop("preset", None)
        layers = [_preset_values(str(base))] if base is not None else []
        configs.append(Config.from_dict(reduce(layer_values, [*layers, values, overrides], {})))
    check_population(configs)
    return configs


def layer_values(merged: dict[str, Any], layer: dict[str, Any]) -> dict[str, Any]:
    """``merged`` updated by ``layer``; a layer that sets one budget and is silent on the other
    replaces the earlier budget (the one rule of every config layering: presets, files, --set,
    specs)."""
    out = {**merged, **layer}
    for key, other in (("episodes", "env_steps"), ("env_steps", "episodes")):
        if layer.get(key) is not None and other not in layer:
            out[other] = None
    return out

