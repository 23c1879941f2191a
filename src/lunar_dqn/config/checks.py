"""How a config's values are checked: raw YAML values coerced to each key's type, and each
key's valid values (:class:`Range`, named in the schema beside the key). Every refusal is one
line naming the key, the value and what it takes. This module knows no key by name but compile
(the rules that take two keys are the schema's own)."""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Sequence
from dataclasses import Field, dataclass, fields
from typing import TYPE_CHECKING, Any

from lunar_dqn.errors import ConfigError

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


@dataclass(frozen=True)
class Range:
    """A key's valid values: ``test(value)`` is true for them, ``words`` says which they are."""

    test: Callable[[Any], bool]
    words: str


def interval(ends: str, words: str | None = None) -> Range:
    """Numbers between two ends written as in maths, each open or closed: ``"(0, 1]"``."""
    low, high = (float(end) for end in ends[1:-1].split(","))
    return Range(lambda v: (low < v if ends[0] == "(" else low <= v) and (v < high if ends[-1] == ")" else v <= high),
                 words or f"in {ends}")


def at_least(low: int, words: str | None = None) -> Range:
    """Numbers from ``low`` up."""
    return Range(lambda v: v >= low, words or f"at least {low}")


def one_of(choices: Sequence[str]) -> Range:
    """One of the words ``choices``."""
    return Range(lambda v: v in choices, f"one of {', '.join(choices)}")


POSITIVE = Range(lambda v: v > 0, "positive")


def check(ok: bool, key: str, value: Any, expected: str) -> None:
    """A one-line refusal of ``key=value`` unless ``ok``."""
    if not ok:
        raise ConfigError(f"{key}={list(value) if isinstance(value, tuple) else value!r} is invalid: "
                          f"expected {expected}")


def check_ranges(config: DataclassInstance) -> None:
    """Raise :class:`ConfigError` naming the first value of ``config`` (a Config) outside its
    key's :class:`Range` (the field's ``valid``; ``None`` passes: a key that may be null)."""
    for f in fields(config):
        valid, value = f.metadata["valid"], getattr(config, f.name)
        if valid is not None and value is not None:
            check(valid.test(value), f.name, value, valid.words)


def coerce_values(known: dict[str, Field], data: Any) -> dict[str, Any]:
    """``data``, a mapping of key to raw YAML value, checked against the fields ``known`` (an
    unknown key is refused naming the closest one) and coerced to each key's type."""
    if not isinstance(data, dict):
        raise ConfigError(f"a config must be a mapping of key: value, got {type(data).__name__}")
    for key in data:
        if key not in known:
            close = difflib.get_close_matches(str(key), list(known), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise ConfigError(f"unknown config key {key!r}{hint}; run `lunar-dqn config show` for the valid keys")
    return {key: coerce(key, known[key].type, raw) for key, raw in data.items()}


# how a user may write a compile mode (YAML 1.1 reads on/off/yes/no unquoted as booleans)
COMPILE_WORDS = {"on": "on", "true": "on", "yes": "on", "off": "off", "false": "off", "no": "off", "auto": "auto"}


def coerce(key: str, annotation: Any, raw: Any, typed: str | None = None) -> Any:
    """Check one raw YAML value against its field's annotation; return it in the field's type.
    ``typed``: the text the user wrote (a ``--set`` value), quoted in the error instead of the
    YAML-parsed value, and taken as it is for a string field YAML read as a number or boolean."""
    kind = str(annotation)
    if key == "compile" and str(raw).strip().lower() in COMPILE_WORDS:  # True and False included
        return COMPILE_WORDS[str(raw).strip().lower()]
    if "None" in kind and raw is None:
        return None
    if kind.startswith("tuple"):
        item = "float" if "float" in kind else "int"
        if not isinstance(raw, list | tuple) or not raw:
            raise _wrong_type(key, raw, typed, f"a list of {item}s")
        return tuple(coerce(key, item, v, typed) for v in raw)
    if kind == "str" and typed is not None and isinstance(raw, bool | int | float):  # e.g. --set env_id=yes
        return typed.strip()
    value = _as_kind(kind, raw)
    if value is None:
        words = next(words for prefix, words in _KIND_WORDS.items() if kind.startswith(prefix))
        raise _wrong_type(key, raw, typed, words)
    return value


def _wrong_type(key: str, raw: Any, typed: str | None, expected: str) -> ConfigError:
    shown = f"--set {key}={typed}" if typed is not None else f"{key}={raw!r}"
    return ConfigError(f"{shown} has the wrong type: expected {expected}")


_KIND_WORDS = {"int": "an integer", "float": "a finite number", "bool": "true or false", "str": "a string",
               "dict": "a mapping of keyword: value"}


def _as_kind(kind: str, raw: Any) -> Any:
    """``raw`` as a value of the annotation ``kind`` (int, float, bool, str, a mapping; ``| None``
    allowed), or None where it is none: numbers may come as strings YAML 1.1 leaves unparsed
    ('1e-4'), never as booleans."""
    if kind.startswith(("int", "float")):
        number = _as_number(raw)
        if kind.startswith("int"):
            return int(number) if number is not None and float(number).is_integer() else None
        return float(number) if number is not None and math.isfinite(number) else None
    if kind.startswith("dict"):
        ok = raw is None or (isinstance(raw, dict) and all(isinstance(k, str) for k in raw))
        return dict(raw or {}) if ok else None
    return raw if isinstance(raw, bool if kind == "bool" else str) else None


def _as_number(raw: Any) -> float | None:
    if isinstance(raw, int | float) and not isinstance(raw, bool):
        return raw
    try:
        return float(raw) if isinstance(raw, str) else None
    except ValueError:
        return None
