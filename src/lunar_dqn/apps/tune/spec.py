"""Tuning specs: a base config, a search space, the objective(s), seeds, sampler and pruner.

A spec is a YAML file with the experiment specs' base keys plus ``space`` and ``objective``; the
format, with an example of every key: docs/tuning.md. A trial's config is: base ← overrides ←
``--set`` ← its sampled values, then its seed (``seed, seed + 1, ...`` for its S seeds, the same
seeds for every trial).

Objectives (one or two; two give a Pareto front):

- ``final_eval`` (maximised): the mean return of the last periodic greedy evaluation (evaluation
  seeds, never the test's).
- ``steps_to_solve`` (minimised): env steps to the first periodic evaluation whose mean reaches
  ``solved_at``; never: 2 × the env-step budget.
- ``seconds_to_solve`` (minimised): the population's wall clock (seconds since it started, its
  evaluations included) at that evaluation; never: 2 × its wall time (the final test included). Trials trained in
  populations of different sizes are not comparable on it.
- ``clock_to_solve`` (minimised): ``steps_to_solve`` times the trial's cost of one env step for one
  agent alone, measured by a short calibration training on this machine after the trial
  (:mod:`lunar_dqn.apps.tune.clock`): the seconds one agent would take, whatever the population;
  never: 2 × the budget at :data:`CLOCK_NEVER_US` per env step, the same for every trial. With
  ``clock_limit_s``, the cost is measured before the trial trains, a seed is stopped at the first
  evaluation past that many seconds of clock, and a solve past it counts as never.
"""

from __future__ import annotations

import difflib
import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from lunar_dqn.apps.specfile import SpecError, parse_base, positive_int
from lunar_dqn.config import Config, check_keys, layer_values, make_config, read_yaml
from lunar_dqn.core.stats import SOLVED_AT, iqm
from lunar_dqn.errors import ConfigError

SPEC_KEYS = ("name", "title", "description", "preset", "config", "overrides", "space", "objective", "solved_at",
             "seeds", "trials", "sampler", "pruner", "enqueue", "clock_limit_s", "aggregate")
DISTRIBUTIONS = ("log_uniform", "uniform", "int", "choice")
# objective -> optimisation direction
OBJECTIVES = {"final_eval": "maximize", "steps_to_solve": "minimize", "seconds_to_solve": "minimize",
              "clock_to_solve": "minimize"}
SAMPLERS = ("tpe", "random", "nsgaii")
# how a trial's per-seed values become its objective value: the interquartile mean (robust: with
# 5 seeds it ignores the best and the worst, so one never-solved seed costs nothing) or the mean
# (a never-solved seed's penalty weighs 1/S of it: the choice for a study that wants every seed)
AGGREGATES = ("iqm", "mean")
PRUNERS = ("none", "median", "percentile", "successive_halving", "hyperband", "threshold")
DEFAULT_TRIALS = 20
NEVER_SOLVED_FACTOR = 2.0  # the *_to_solve penalty, in budgets (env steps) or training times (seconds)
# clock_to_solve's penalty prices the never-solved budget at this cost per env step, the same for
# every trial (at the trial's own cost a cheap config that never solves would beat one that
# solves): slower than any config measured here (the default: 3,356 µs on a loaded 2-core EPYC)
CLOCK_NEVER_US = 5_000.0
DEFAULT_SAMPLER_SEED = 0


def combine(aggregate: str, values: list[float]) -> float:
    """Per-seed values → one value: their IQM or their mean (``aggregate``, one of AGGREGATES)."""
    return iqm(values) if aggregate == "iqm" else float(sum(values) / len(values))


class TuneSpecError(SpecError):
    """A tuning spec (or an option given with it) is missing, malformed or inconsistent."""


@dataclass(frozen=True)
class Param:
    """One searched config key and its distribution."""

    name: str
    kind: str                          # one of DISTRIBUTIONS
    low: float = 0.0                   # log_uniform, uniform, int
    high: float = 0.0
    step: int | None = None            # int only
    log: bool = False                  # int only (log_uniform is always log)
    choices: tuple[Any, ...] = ()      # choice: the config values

    def distribution(self) -> Any:
        """The Optuna distribution (choices of lists or mappings are encoded as JSON strings)."""
        from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

        if self.kind == "log_uniform":
            return FloatDistribution(self.low, self.high, log=True)
        if self.kind == "uniform":
            return FloatDistribution(self.low, self.high)
        if self.kind == "int":
            return IntDistribution(int(self.low), int(self.high), log=self.log, step=self.step or 1)
        return CategoricalDistribution([encode(c) for c in self.choices])

    def decode(self, value: Any) -> Any:
        """An Optuna parameter value → the config value."""
        if self.kind == "choice":
            for choice in self.choices:
                if encode(choice) == value:
                    return choice
            raise TuneSpecError(f"{self.name}={value!r} is not one of the choices of the space")
        return int(value) if self.kind == "int" else float(value)

    def encode_value(self, value: Any) -> Any:
        """A config value → the Optuna parameter value; refuses one outside the distribution."""
        if self.kind == "choice":
            if encode(value) not in [encode(c) for c in self.choices]:
                raise TuneSpecError(f"enqueue: {self.name}={value!r} is not one of the choices "
                                    f"{list(self.choices)}")
            return encode(value)
        if isinstance(value, bool) or not isinstance(value, int | float) or not self.low <= value <= self.high:
            raise TuneSpecError(f"enqueue: {self.name}={value!r} is outside the space [{self.low}, {self.high}]")
        return int(value) if self.kind == "int" else float(value)

    def values_to_check(self) -> list[Any]:
        """Values whose configs must be valid: the ends of a range, every choice."""
        if self.kind == "choice":
            return list(self.choices)
        return [int(self.low), int(self.high)] if self.kind == "int" else [self.low, self.high]


def encode(value: Any) -> Any:
    """Optuna's categorical choices are None, bool, int, float or str: lists and mappings as JSON."""
    return json.dumps(value) if isinstance(value, list | tuple | dict) else value


@dataclass(frozen=True)
class TuneSpec:
    """A validated tuning spec."""

    name: str
    title: str
    description: str
    preset: str | None
    config_file: Path | None
    overrides: dict[str, Any]
    space: tuple[Param, ...]
    objectives: tuple[str, ...]
    solved_at: float
    seeds: int
    trials: int
    sampler: dict[str, Any]            # {"name": ..., keyword arguments}
    pruner: dict[str, Any]
    enqueue: tuple[dict[str, Any], ...]
    raw: dict[str, Any] = field(default_factory=dict)
    clock_limit_s: float | None = None  # clock_to_solve: a seed past this many seconds is stopped, never solved
    aggregate: str = "iqm"              # one of AGGREGATES: a trial's value from its seeds' values

    def combine(self, values: list[float]) -> float:
        """A trial's value of one objective from its seeds' values (``aggregate``)."""
        return combine(self.aggregate, values)

    @property
    def directions(self) -> list[str]:
        return [OBJECTIVES[o] for o in self.objectives]

    @property
    def keys(self) -> list[str]:
        return [p.name for p in self.space]

    def base(self, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
        """The overrides every trial shares: the spec's, then ``--set``'s."""
        return layer_values(dict(self.overrides), dict(overrides or {}))

    def config(self, values: dict[str, Any], overrides: dict[str, Any] | None = None, seed_index: int = 0) -> Config:
        """The config of a trial with config ``values`` (decoded), for its ``seed_index``-th seed."""
        config = make_config(self.preset, self.config_file, layer_values(self.base(overrides), values))
        return config.replace(seed=config.seed + seed_index) if seed_index else config

    def decode(self, params: dict[str, Any]) -> dict[str, Any]:
        """Optuna params → config values."""
        by_name = {p.name: p for p in self.space}
        return {name: by_name[name].decode(value) for name, value in params.items() if name in by_name}

    def check(self, overrides: dict[str, Any] | None = None, seeds: int | None = None) -> None:
        """Raise :class:`TuneSpecError` if the base, ``--set``, a value of the space or ``seeds``
        gives an invalid config, or an objective cannot be measured with it."""
        overrides = dict(overrides or {})
        for key in overrides:
            if key in self.keys:
                raise TuneSpecError(f"--set {key}=... conflicts with the space of {self.name}, which searches {key}; "
                                    "drop the --set or the key from the space")
        if seeds is not None and seeds < 1:
            raise TuneSpecError(f"--seeds {seeds} is invalid: expected at least 1")
        try:
            base = self.config({}, overrides)
        except ConfigError as exc:
            raise TuneSpecError(f"spec {self.name}: {exc}") from None
        configs = [base]
        for p in self.space:
            for value in p.values_to_check():
                try:
                    configs.append(self.config({p.name: value}, overrides))
                except ConfigError as exc:
                    raise TuneSpecError(f"spec {self.name}: space.{p.name}: {exc}") from None
        for config in configs:
            if not config.eval_every:
                raise TuneSpecError(f"spec {self.name}: the objective needs periodic evaluations, but eval_every is 0; "
                                    "set eval_every to a positive number of env steps")
            steps_based = [o for o in self.objectives if o in ("steps_to_solve", "clock_to_solve")]
            if steps_based and config.budget[0] != "env_steps":
                raise TuneSpecError(f"spec {self.name}: {steps_based[0]} needs a budget in env_steps "
                                    "(its penalty is 2 x the budget); set env_steps instead of episodes")


def load_tune_spec(path: str | Path) -> TuneSpec:
    """Read and validate a tuning spec file (the format: docs/tuning.md)."""
    path = Path(path)
    return parse_tune_spec(read_yaml(path, f"tuning spec {path}", TuneSpecError), path.stem, path.parent)


def parse_tune_spec(data: Any, default_name: str, folder: Path | None = None) -> TuneSpec:
    """Validate a spec mapping; every range's ends and every choice are checked as configs."""
    check_keys(data, f"tuning spec {default_name}", SPEC_KEYS, TuneSpecError)
    name = str(data.get("name") or default_name)
    where = f"tuning spec {name}"
    preset, config_file = parse_base(data, where, folder, TuneSpecError)
    overrides = data.get("overrides") or {}
    if not isinstance(overrides, dict):
        raise TuneSpecError(f"{where}: overrides must be a mapping of key: value")
    space = _space(data.get("space"), where)
    for key in overrides:
        if key in {p.name for p in space}:
            raise TuneSpecError(f"{where}: {key} is both in overrides and in the space; keep one")
    objectives = _objectives(data.get("objective", "final_eval"), where)
    solved_at = data.get("solved_at", SOLVED_AT)
    if isinstance(solved_at, bool) or not isinstance(solved_at, int | float) or not math.isfinite(solved_at):
        raise TuneSpecError(f"{where}: solved_at={solved_at!r} is invalid: expected a number (a greedy mean return)")
    seeds = positive_int(data.get("seeds", 1), "seeds", where, TuneSpecError)
    trials = positive_int(data.get("trials", DEFAULT_TRIALS), "trials", where, TuneSpecError)
    sampler = _named(data.get("sampler", "tpe"), "sampler", SAMPLERS, where)
    sampler.setdefault("seed", DEFAULT_SAMPLER_SEED)
    pruner = _named(data.get("pruner", "none"), "pruner", PRUNERS, where)
    if pruner["name"] != "none" and objectives != ("final_eval",):
        raise TuneSpecError(f"{where}: a pruner needs the single objective final_eval (it compares evaluation "
                            f"means), got {', '.join(objectives)}; set pruner: none")
    clock_limit_s = data.get("clock_limit_s")
    if clock_limit_s is not None:
        if isinstance(clock_limit_s, bool) or not isinstance(clock_limit_s, int | float) or not clock_limit_s > 0:
            raise TuneSpecError(f"{where}: clock_limit_s={clock_limit_s!r} is invalid: expected a positive "
                                "number of seconds")
        if "clock_to_solve" not in objectives:
            raise TuneSpecError(f"{where}: clock_limit_s needs the objective clock_to_solve; drop it or "
                                "set objective: clock_to_solve")
    aggregate = data.get("aggregate", "iqm")
    if aggregate not in AGGREGATES:
        raise TuneSpecError(f"{where}: aggregate={aggregate!r} is invalid: expected one of {', '.join(AGGREGATES)}")
    enqueue_raw = data.get("enqueue") or []
    if not isinstance(enqueue_raw, list) or not all(isinstance(e, dict) for e in enqueue_raw):
        raise TuneSpecError(f"{where}: enqueue must be a list of {{key: value}} mappings of keys in the space")
    by_name = {p.name: p for p in space}
    for item in enqueue_raw:
        for key, value in item.items():
            if key not in by_name:
                raise TuneSpecError(f"{where}: enqueue names {key!r}, which is not in the space; "
                                    f"the space searches {', '.join(by_name)}")
            by_name[key].encode_value(value)
    spec = TuneSpec(name, str(data.get("title") or name), str(data.get("description") or ""), preset, config_file,
                    dict(overrides), space, objectives, float(solved_at), seeds, trials, sampler, pruner,
                    tuple(dict(e) for e in enqueue_raw), data,
                    None if clock_limit_s is None else float(clock_limit_s), aggregate)
    spec.check()
    return spec


def _space(raw: Any, where: str) -> tuple[Param, ...]:
    if not isinstance(raw, dict) or not raw:
        raise TuneSpecError(f"{where}: space must be a non-empty mapping of config key: distribution, "
                            "e.g. learning_rate: {log_uniform: [1.0e-4, 3.0e-3]}")
    known = [f.name for f in fields(Config) if f.name != "seed"]
    out = []
    for key, dist in raw.items():
        if key == "seed":
            raise TuneSpecError(f"{where}: seed cannot be searched; use seeds: N for seeds per trial")
        if key not in known:
            close = difflib.get_close_matches(str(key), known, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise TuneSpecError(f"{where}: space has unknown config key {key!r}{hint}; "
                                "run `lunar-dqn config show` for the valid keys")
        out.append(_param(str(key), dist, f"{where}: space.{key}"))
    return tuple(out)


def _param(name: str, dist: Any, where: str) -> Param:
    kinds = [k for k in (dist if isinstance(dist, dict) else {}) if k in DISTRIBUTIONS]
    if not isinstance(dist, dict) or len(kinds) != 1:
        raise TuneSpecError(f"{where} must name one distribution, one of {', '.join(DISTRIBUTIONS)}, "
                            f"e.g. {{log_uniform: [1.0e-4, 3.0e-3]}}; got {dist!r}")
    kind = kinds[0]
    extra = set(dist) - {kind} - ({"step", "log"} if kind == "int" else set())
    if extra:
        raise TuneSpecError(f"{where}: unknown option {sorted(extra)[0]!r} for {kind}"
                            + ("; int takes step and log" if kind == "int" else ""))
    value = dist[kind]
    if kind == "choice":
        if not isinstance(value, list) or not value:
            raise TuneSpecError(f"{where}: choice needs a non-empty list of values")
        encoded = [encode(v) for v in value]
        if len(set(map(str, encoded))) != len(encoded):
            raise TuneSpecError(f"{where}: choice lists a value twice")
        return Param(name, kind, choices=tuple(value))
    if not isinstance(value, list) or len(value) != 2:
        raise TuneSpecError(f"{where}: {kind} needs [low, high], got {value!r}")
    low, high = (_number(v, where, integer=kind == "int") for v in value)
    if low > high:
        raise TuneSpecError(f"{where}: low {low} > high {high}; write [low, high]")
    if kind == "log_uniform" and low <= 0:
        raise TuneSpecError(f"{where}: log_uniform needs low > 0, got {low}")
    step = dist.get("step")
    log = dist.get("log", False)
    if kind == "int":
        if step is not None and (isinstance(step, bool) or not isinstance(step, int) or step < 1):
            raise TuneSpecError(f"{where}: step={step!r} is invalid: expected a positive integer")
        if not isinstance(log, bool):
            raise TuneSpecError(f"{where}: log={log!r} is invalid: expected true or false")
        if log and (low < 1 or (step or 1) != 1):
            raise TuneSpecError(f"{where}: log needs low >= 1 and no step")
    return Param(name, kind, low, high, step, bool(log))  # _number: int bounds for int, else float


def _number(value: Any, where: str, integer: bool) -> float:
    number: Any = value
    if isinstance(value, str):  # YAML 1.1 leaves 1e-4 (no dot) a string
        try:
            number = float(value)
        except ValueError:
            number = None
    if isinstance(number, bool) or not isinstance(number, int | float) or not math.isfinite(number):
        raise TuneSpecError(f"{where}: {value!r} is not a finite number")
    if integer and not float(number).is_integer():
        raise TuneSpecError(f"{where}: int needs integer bounds, got {value!r}")
    return int(number) if integer else float(number)


def _objectives(raw: Any, where: str) -> tuple[str, ...]:
    items = raw if isinstance(raw, list) else [raw]
    if not items or len(items) > 2:
        raise TuneSpecError(f"{where}: objective must be one or two of {', '.join(OBJECTIVES)}")
    for item in items:
        if item not in OBJECTIVES:
            raise TuneSpecError(f"{where}: unknown objective {item!r}; choose one or two of {', '.join(OBJECTIVES)}")
    if len(set(items)) != len(items):
        raise TuneSpecError(f"{where}: objective lists {items[0]} twice")
    return tuple(str(i) for i in items)


def _named(raw: Any, key: str, names: tuple[str, ...], where: str) -> dict[str, Any]:
    """``tpe`` or ``{name: tpe, seed: 0}`` → ``{"name": "tpe", "seed": 0}``."""
    if raw is None:
        raw = "none" if key == "pruner" else "tpe"
    value = {"name": raw} if isinstance(raw, str) else dict(raw) if isinstance(raw, dict) else None
    if value is None or value.get("name") not in names:
        got = value.get("name") if isinstance(value, dict) else raw
        raise TuneSpecError(f"{where}: unknown {key} {got!r}; choose one of {', '.join(names)} "
                            f"(or {{name: NAME, keyword: value}})")
    return value
