"""What experiment specs and tuning specs share: the spec error, a spec's base (a preset or a
config file), positive counts, value labels, what differs between two recorded runs of a
folder, and the default population size (how their layers merge is config.layer_values). Both
apps build on this module; neither imports the other.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lunar_dqn.errors import ConfigError

DEFAULT_POPULATION = 12  # the most runs (or trials) trained together as one population


class SpecError(ConfigError):
    """An experiment spec is missing, malformed or inconsistent."""


def format_value(value: Any) -> str:
    """A value as a short label: ``[256, 128]`` → ``256/128``, ``0.0001`` → ``1e-4``; floats
    rounded to 3 significant digits below 0.01 (``0.00207614104200153`` → ``2.08e-3``) and to 4
    above (``0.98604`` → ``0.986``)."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list | tuple):
        return "/".join(format_value(v) for v in value)
    if isinstance(value, float):
        if value != 0 and abs(value) < 0.01:
            mantissa, exponent = f"{value:.2e}".split("e")
            return f"{mantissa.rstrip('0').rstrip('.')}e{int(exponent)}"
        return str(int(value)) if value.is_integer() else f"{value:.4g}"
    if isinstance(value, dict):
        return ",".join(f"{k}={format_value(v)}" for k, v in value.items())
    return str(value)


def parse_base(data: dict[str, Any], where: str, folder: Path | None,
               error: type[SpecError] = SpecError) -> tuple[str | None, Path | None]:
    """A spec's base: (preset name, None) or (None, config file), a relative file taken from
    ``folder`` (the spec's own); ``default`` when the spec names neither."""
    if data.get("preset") is not None and data.get("config") is not None:
        raise error(f"{where}: give either preset or config, not both")
    if data.get("config") is None:
        return str(data.get("preset") or "default"), None
    config_file = Path(str(data["config"]))
    if folder is not None and not config_file.is_absolute():
        config_file = folder / config_file
    return None, config_file


def positive_int(value: Any, key: str, where: str, error: type[SpecError] = SpecError) -> int:
    """``value`` where it is an int of at least 1 (a bool is not), else ``error`` naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise error(f"{where}: {key}={value!r} is invalid: expected a positive integer")
    return value


def _pairs(mapping: dict[str, Any] | None) -> str:
    return " ".join(f"{k}={v}" for k, v in (mapping or {}).items()) or "none"


def what_changed(old: dict[str, Any], new: dict[str, Any]) -> str:
    """Which options differ between a recorded manifest entry and a new one, e.g.
    "--seeds 2 → 3; --set episodes: 5 → 10; spec key axes"."""
    parts = []
    if old.get("seeds") != new.get("seeds"):
        parts.append(f"--seeds {old.get('seeds')} → {new.get('seeds')}")
    if (old.get("variant_seeds") or {}) != (new.get("variant_seeds") or {}):
        parts.append(f"--variant-seeds {_pairs(old.get('variant_seeds'))} → {_pairs(new.get('variant_seeds'))}")
    before, after = old.get("set") or {}, new.get("set") or {}
    for key in sorted(set(before) | set(after)):
        if before.get(key, "unset") != after.get(key, "unset"):
            parts.append(f"--set {key}: {before.get(key, 'unset')} → {after.get(key, 'unset')}")
    spec_before, spec_after = old.get("spec") or {}, new.get("spec") or {}
    keys = [k for k in dict.fromkeys([*spec_before, *spec_after]) if spec_before.get(k) != spec_after.get(k)]
    if keys:
        parts.append(f"spec {'keys' if len(keys) > 1 else 'key'} {', '.join(keys)}")
    return "; ".join(parts) or "the runs' configs differ"
