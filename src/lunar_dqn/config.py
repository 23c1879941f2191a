"""What a training run is: one typed, validated, serialisable :class:`Config`.

The dataclass defaults below *are* the ``default`` preset (one place for each default); every
other preset in ``presets/*.yaml`` lists only what it changes. Names follow the paper where it
has one (α → ``learning_rate``, γ → ``gamma``, ε_decay → ``epsilon_decay``).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from lunar_dqn.errors import ConfigError

EPSILON_SCHEDULES = ("per_episode", "per_step", "linear")
LEARNING_RATE_SCHEDULES = ("constant", "linear", "cosine")
LOSSES = ("mse", "huber")
TRUNCATIONS = ("bootstrap", "terminal")
REPLAYS = ("uniform", "prioritized")
DEVICES = ("auto", "cpu", "cuda")
COMPILE_MODES = ("auto", "on", "off")

# Fields that fix tensor shapes or code paths: every agent of one population must share them.
# Every other field is a number (or a seed) and may differ between agents.
SHARED_FIELDS = (
    "env_id",
    "env_kwargs",
    "num_envs",
    "hidden_sizes",
    "layer_norm",
    "dueling",
    "memory_size",
    "batch_size",
    "epsilon_schedule",
    "double_dqn",
    "loss",
    "truncation",
    "n_step",
    "replay",
    "priority_alpha",
    "priority_beta",
    "priority_eps",
    "eval_every",
    "eval_episodes",
    "eval_epsilon",
    "keep_best",
    "stop_when_solved",
    "confirm_episodes",
    "ship_first_solved",
    "test_trials",
    "test_episodes",
    "checkpoint_every",
    "capture_video",
    "video_every",
    "device",
    "compile",
)


# Keys added after runs were first saved, and the value those runs trained with: a saved config
# without one of them means this, whatever today's default is (see Config.from_saved).
REPLAY_KEYS: dict[str, Any] = {"replay": "uniform", "priority_alpha": 0.6, "priority_beta": 0.4, "priority_eps": 1e-6}
# The stop rule and ε counted in env steps (issue 44): off, as every run before them trained.
SOLVE_KEYS: dict[str, Any] = {"stop_when_solved": False, "solve_threshold": None, "confirm_episodes": 100,
                              "epsilon_steps": None, "ship_first_solved": False, "confirm_margin": 0.0}
SAVED_BEFORE: dict[str, Any] = {"n_step": 1, "compile": "off", "num_envs": 1, **REPLAY_KEYS, **SOLVE_KEYS}

# Keys added after run ids were first committed (docs/reproduction/), at the value that trains as
# the code before them did: a run's id (a hash of its config) leaves them out at that value, so
# the same run keeps its id and a committed result is still found.
ID_NEUTRAL: dict[str, Any] = {"num_envs": 1, **REPLAY_KEYS, **SOLVE_KEYS}


@dataclass(frozen=True)
class Config:
    """Every hyperparameter of one agent. Built only through :func:`make_config` or
    :meth:`Config.from_dict`, which validate; units are given per field."""

    # environment
    env_id: str = field(default="LunarLander-v3", metadata={"help": "Gymnasium env id (discrete actions, vector observation)"})
    env_kwargs: dict[str, Any] = field(default_factory=dict, metadata={"help": "keyword arguments for gymnasium.make, e.g. gravity, enable_wind, wind_power, turbulence_power"})
    seed: int = field(default=0, metadata={"help": "seed of this agent: initial weights, exploration, replay sampling, env resets"})
    num_envs: int = field(default=8, metadata={"help": "environments each agent steps at once (E); every count in env steps (budget, learning_starts, train_every, target_update, eval_every, ε) counts all of them"})
    # network and optimizer
    hidden_sizes: tuple[int, ...] = field(default=(64, 64), metadata={"help": "hidden layer widths (ReLU between layers)"})
    layer_norm: bool = field(default=True, metadata={"help": "LayerNorm (learned gain and shift) before each hidden ReLU"})
    dueling: bool = field(default=True, metadata={"help": "dueling head: the last layer gives V(s) and A(s, ·), Q = V + A − mean A"})
    learning_rate: float = field(default=2.8338929711715878e-3, metadata={"help": "Adam step size α (at the start, under a schedule)"})
    learning_rate_schedule: str = field(default="constant", metadata={"help": "constant, linear or cosine: α over the budget, from learning_rate to learning_rate × learning_rate_floor"})
    learning_rate_floor: float = field(default=0.1, metadata={"help": "the schedule's last α as a fraction of learning_rate"})
    adam_betas: tuple[float, float] = field(default=(0.9, 0.999), metadata={"help": "Adam (β1, β2)"})
    adam_eps: float = field(default=1e-8, metadata={"help": "Adam ε"})
    # Q-learning
    gamma: float = field(default=0.99, metadata={"help": "discount factor γ"})
    epsilon_schedule: str = field(default="linear", metadata={"help": "per_episode (paper's code), per_step (paper's text) or linear"})
    epsilon_start: float = field(default=1.0, metadata={"help": "ε_start"})
    epsilon_min: float = field(default=0.1, metadata={"help": "ε_min (floor)"})
    epsilon_decay: float = field(default=0.998, metadata={"help": "ε_decay: factor per episode or per step (exponential schedules)"})
    epsilon_fraction: float = field(default=0.15, metadata={"help": "linear schedule: fraction of the budget over which ε falls to ε_min (when epsilon_steps is null)"})
    epsilon_steps: int | None = field(default=16_000, metadata={"help": "linear schedule: env steps over which ε falls to ε_min (all of an agent's envs counted), whatever the budget; null = epsilon_fraction of the budget"})
    memory_size: int = field(default=50_000, metadata={"help": "replay memory capacity (transitions)"})
    batch_size: int = field(default=64, metadata={"help": "replay sample size per gradient step"})
    learning_starts: int = field(default=1_000, metadata={"help": "env steps (transitions stored) before learning starts"})
    train_every: int = field(default=8, metadata={"help": "environment steps between learning phases"})
    gradient_steps: int = field(default=3, metadata={"help": "gradient steps per learning phase"})
    n_step: int = field(default=2, metadata={"help": "n-step returns: the target sums n discounted rewards, then bootstraps with γⁿ; 1 = the paper's one-step target"})
    replay: str = field(default="uniform", metadata={"help": "uniform, or prioritized (Schaul et al. 2016, proportional): sample by (|TD error| + priority_eps)^priority_alpha, weight by importance"})
    priority_alpha: float = field(default=0.6, metadata={"help": "prioritized replay: α, how much priorities count (0 = uniform)"})
    priority_beta: float = field(default=0.4, metadata={"help": "prioritized replay: β of the importance weights at the start, annealed to 1 over the budget"})
    priority_eps: float = field(default=1e-6, metadata={"help": "prioritized replay: ε added to |TD error|, so that no transition's priority is 0"})
    target_update: int = field(default=1250, metadata={"help": "env steps between target syncs; 0 = no target network (bootstrap from the online net)"})
    target_tau: float = field(default=1.0, metadata={"help": "1.0 = hard copy; below 1 = Polyak averaging at each sync"})
    double_dqn: bool = field(default=True, metadata={"help": "choose a' with the online net, value it with the target net"})
    loss: str = field(default="huber", metadata={"help": "mse or huber (δ = 1)"})
    divergence_loss: float = field(default=1e10, metadata={"help": "a TD loss above this (or not finite) marks the agent diverged: it stops learning"})
    max_grad_norm: float = field(default=10.0, metadata={"help": "per-agent gradient norm clip; 0 = none"})
    truncation: str = field(default="bootstrap", metadata={"help": "time limit: bootstrap through it, or treat as terminal (old gym)"})
    # budget and stop rules
    episodes: int | None = field(default=None, metadata={"help": "budget in episodes (exactly one of episodes, env_steps)"})
    env_steps: int | None = field(default=200_000, metadata={"help": "budget in environment steps"})
    stop_mean_reward: float | None = field(default=None, metadata={"help": "stop once the 100-episode training mean reaches this (paper's early stop); null = never"})
    stop_when_solved: bool = field(default=True, metadata={"help": "stop an agent once a periodic evaluation reaches solve_threshold and a confirmation of confirm_episodes greedy episodes on other fresh seeds agrees; the confirmed weights are saved and tested (the budget becomes a cap; with eval_every 0 nothing stops it)"})
    solve_threshold: float | None = field(default=None, metadata={"help": "the mean reward that counts as solved (landed) for stop_when_solved; null = the env's reward_threshold (200 for LunarLander)"})
    confirm_episodes: int = field(default=100, metadata={"help": "greedy episodes of the confirmation stop_when_solved asks for, on seeds that no evaluation, test or training uses"})
    confirm_margin: float = field(default=20.0, metadata={"help": "the confirmation must reach solve_threshold plus this margin (a 100-episode mean's standard error is about 10 on LunarLander), so that a lander just under the threshold is less often let through"})
    ship_first_solved: bool = field(default=False, metadata={"help": "a population as insurance: the first agent confirmed solved ends the whole run and is the one tested; the others stop untested (needs stop_when_solved; train --until-first-solved)"})
    # evaluation, test, checkpoints
    eval_every: int = field(default=10_000, metadata={"help": "env steps between greedy evaluations; 0 = none"})
    eval_episodes: int = field(default=30, metadata={"help": "episodes per periodic evaluation"})
    keep_best: bool = field(default=True, metadata={"help": "test and save the weights of the best periodic evaluation (its seeds are disjoint from the test's), not the last"})
    eval_average: float = field(default=0.002, metadata={"help": "evaluation weights: a Polyak average of the online weights, ē ← ē + rate·(θ − ē) per gradient step, evaluated, tested and saved in place of θ; 0 = θ itself"})
    eval_epsilon: float = field(default=0.0, metadata={"help": "ε used by evaluations and the final test"})
    test_trials: int = field(default=10, metadata={"help": "final test: number of trials"})
    test_episodes: int = field(default=100, metadata={"help": "final test: episodes per trial"})
    capture_video: bool = field(default=False, metadata={"help": "record a greedy episode to videos/ every video_every evaluations"})
    video_every: int = field(default=1, metadata={"help": "evaluations between videos (with capture_video)"})
    checkpoint_every: int = field(default=50, metadata={"help": "episodes between checkpoints (also at exit); 0 = at exit only"})
    device: str = field(default="auto", metadata={"help": "cpu, cuda or auto (CPU for small networks)"})
    compile: str = field(default="auto", metadata={"help": "torch.compile the gradient step: on, off, or auto (on where it works and the budget repays the compile)"})

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Config:
        """Build and validate from a mapping of field name to value (unknown keys rejected)."""
        if not isinstance(data, dict):
            raise ConfigError(f"a config must be a mapping of key: value, got {type(data).__name__}")
        known = {f.name: f for f in fields(cls)}
        values: dict[str, Any] = {}
        for key, raw in data.items():
            if key not in known:
                raise ConfigError(f"unknown config key {key!r}{_suggest(str(key), known)}; "
                                  "run `lunar-dqn config show` for the valid keys")
            values[key] = _coerce(key, known[key].type, raw)
        config = cls(**values)
        config.validate()
        return config

    @classmethod
    def from_saved(cls, data: dict[str, Any]) -> Config:
        """A config a run saved (its config.yaml, a model file's metadata): a key added to the
        package after the run was written takes the value the run trained with, not today's
        default (:data:`SAVED_BEFORE`)."""
        return cls.from_dict({**SAVED_BEFORE, **data})

    def to_dict(self) -> dict[str, Any]:
        """Plain types only (lists, not tuples), ready for YAML or JSON."""
        out = dataclasses.asdict(self)
        out["hidden_sizes"] = list(self.hidden_sizes)
        out["adam_betas"] = list(self.adam_betas)
        return out

    def replace(self, **changes: Any) -> Config:
        """A copy with some fields changed, validated like any other config."""
        return Config.from_dict({**self.to_dict(), **changes})

    @property
    def budget(self) -> tuple[str, int]:
        """("episodes", n) or ("env_steps", n)."""
        if self.episodes is not None:
            return "episodes", self.episodes
        assert self.env_steps is not None
        return "env_steps", self.env_steps

    @property
    def replay_ratio(self) -> float:
        """Sampled transitions per env step: gradient_steps × batch_size ÷ train_every (all of an
        agent's envs counted)."""
        return self.gradient_steps * self.batch_size / self.train_every

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first invalid value and its valid range."""
        c = self
        _check(bool(c.env_id), "env_id", c.env_id, "a Gymnasium id such as LunarLander-v3")
        _check(len(c.hidden_sizes) >= 1 and all(h >= 1 for h in c.hidden_sizes), "hidden_sizes",
               list(c.hidden_sizes), "a list of positive widths, e.g. [256, 128]")
        _check(0 < c.learning_rate < 1, "learning_rate", c.learning_rate, "in (0, 1)")
        _check(len(c.adam_betas) == 2 and all(0 <= b < 1 for b in c.adam_betas), "adam_betas",
               list(c.adam_betas), "two numbers in [0, 1), e.g. [0.9, 0.999]")
        _check(c.learning_rate_schedule in LEARNING_RATE_SCHEDULES, "learning_rate_schedule",
               c.learning_rate_schedule, f"one of {', '.join(LEARNING_RATE_SCHEDULES)}")
        _check(0 < c.learning_rate_floor <= 1, "learning_rate_floor", c.learning_rate_floor, "in (0, 1]")
        _check(0 <= c.eval_average < 1, "eval_average", c.eval_average,
               "in [0, 1): 0 = evaluate the online weights, e.g. 0.005 for an average over about 200 steps")
        _check(0 < c.adam_eps < 1, "adam_eps", c.adam_eps, "in (0, 1)")
        _check(0 <= c.gamma <= 1, "gamma", c.gamma, "in [0, 1]")
        _check(c.epsilon_schedule in EPSILON_SCHEDULES, "epsilon_schedule", c.epsilon_schedule,
               f"one of {', '.join(EPSILON_SCHEDULES)}")
        for name in ("epsilon_start", "epsilon_min", "eval_epsilon"):
            _check(0 <= getattr(c, name) <= 1, name, getattr(c, name), "in [0, 1]")
        _check(c.epsilon_min <= c.epsilon_start, "epsilon_min", c.epsilon_min,
               f"at most epsilon_start ({c.epsilon_start})")
        _check(0 < c.epsilon_decay <= 1, "epsilon_decay", c.epsilon_decay, "in (0, 1]")
        _check(0 < c.epsilon_fraction <= 1, "epsilon_fraction", c.epsilon_fraction, "in (0, 1]")
        if c.epsilon_steps is not None:
            _check(c.epsilon_steps >= 1, "epsilon_steps", c.epsilon_steps,
                   "a positive number of env steps, or null for epsilon_fraction of the budget")
        _check(1 <= c.num_envs <= 256, "num_envs", c.num_envs, "an integer from 1 to 256")
        _check(c.memory_size >= 1, "memory_size", c.memory_size, "at least 1")
        _check(1 <= c.batch_size <= c.memory_size, "batch_size", c.batch_size,
               f"between 1 and memory_size ({c.memory_size})")
        _check(c.batch_size <= c.learning_starts, "learning_starts", c.learning_starts,
               f"at least batch_size ({c.batch_size})")
        _check(c.train_every >= 1, "train_every", c.train_every, "at least 1")
        _check(c.gradient_steps >= 1, "gradient_steps", c.gradient_steps, "at least 1")
        _check(1 <= c.n_step <= 100, "n_step", c.n_step, "an integer from 1 (one-step targets) to 100")
        _check(c.replay in REPLAYS, "replay", c.replay, f"one of {', '.join(REPLAYS)}")
        _check(0 <= c.priority_alpha <= 1, "priority_alpha", c.priority_alpha, "in [0, 1]")
        _check(0 <= c.priority_beta <= 1, "priority_beta", c.priority_beta, "in [0, 1]")
        _check(c.priority_eps > 0, "priority_eps", c.priority_eps, "positive")
        _check(c.target_update >= 0, "target_update", c.target_update,
               "0 (no target network) or a period in env steps")
        _check(0 < c.target_tau <= 1, "target_tau", c.target_tau, "in (0, 1]")
        _check(c.loss in LOSSES, "loss", c.loss, f"one of {', '.join(LOSSES)}")
        _check(c.divergence_loss > 0, "divergence_loss", c.divergence_loss, "positive")
        _check(c.max_grad_norm >= 0, "max_grad_norm", c.max_grad_norm, "0 (no clipping) or positive")
        _check(c.truncation in TRUNCATIONS, "truncation", c.truncation,
               f"one of {', '.join(TRUNCATIONS)}")
        if (c.episodes is None) == (c.env_steps is None):
            raise ConfigError("set exactly one budget: episodes or env_steps (set the other to null), "
                              f"got episodes={c.episodes}, env_steps={c.env_steps}")
        if c.episodes is not None:
            _check(c.episodes >= 1, "episodes", c.episodes, "at least 1")
        if c.env_steps is not None:
            _check(c.env_steps >= 1, "env_steps", c.env_steps, "at least 1")
        for name in ("eval_every", "checkpoint_every"):
            _check(getattr(c, name) >= 0, name, getattr(c, name), "0 (off) or positive")
        _check(c.confirm_margin >= 0, "confirm_margin", c.confirm_margin, "0 or a positive reward margin, e.g. 20")
        if c.ship_first_solved and not c.stop_when_solved:
            raise ConfigError("ship_first_solved ends a run at its first confirmed solve: set stop_when_solved: true "
                              "as well, or ship_first_solved: false")
        for name in ("eval_episodes", "test_trials", "test_episodes", "video_every", "confirm_episodes"):
            _check(getattr(c, name) >= 1, name, getattr(c, name), "at least 1")
        _check(c.device in DEVICES, "device", c.device, f"one of {', '.join(DEVICES)}")
        _check(c.compile in COMPILE_MODES, "compile", c.compile, f"one of {', '.join(COMPILE_MODES)}")
        _check(c.seed >= 0, "seed", c.seed, "a non-negative integer")


def _check(ok: bool, key: str, value: Any, expected: str) -> None:
    if not ok:
        raise ConfigError(f"{key}={value!r} is invalid: expected {expected}")


def _suggest(key: str, known: dict[str, Any]) -> str:
    close = difflib.get_close_matches(key, list(known), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


# how a user may write a compile mode (YAML 1.1 reads on/off/yes/no unquoted as booleans)
COMPILE_WORDS = {"on": "on", "true": "on", "yes": "on", "off": "off", "false": "off", "no": "off", "auto": "auto"}


def _coerce(key: str, annotation: Any, raw: Any, typed: str | None = None) -> Any:
    """Check one raw YAML value against its field's annotation; return it in the field's type.
    ``typed``: the text the user wrote (a ``--set`` value), quoted in the error instead of the
    YAML-parsed value, and taken as it is for a string field YAML read as a number or boolean."""
    kind = str(annotation)

    def fail(expected: str) -> ConfigError:
        shown = f"--set {key}={typed}" if typed is not None else f"{key}={raw!r}"
        return ConfigError(f"{shown} has the wrong type: expected {expected}")

    if key == "compile" and (isinstance(raw, bool) or str(raw).strip().lower() in COMPILE_WORDS):
        word = ("on" if raw else "off") if isinstance(raw, bool) else str(raw).strip().lower()
        return COMPILE_WORDS[word]

    if "None" in kind and raw is None:
        return None
    if kind.startswith("int"):
        value = _as_number(raw)
        if value is None or not float(value).is_integer():
            raise fail("an integer")
        return int(value)
    if kind.startswith("float"):
        value = _as_number(raw)
        if value is None or not math.isfinite(value):
            raise fail("a finite number")
        return float(value)
    if kind == "bool":
        if not isinstance(raw, bool):
            raise fail("true or false")
        return raw
    if kind == "str":
        if typed is not None and isinstance(raw, bool | int | float):  # e.g. --set env_id=yes
            return typed.strip()
        if not isinstance(raw, str):
            raise fail("a string")
        return raw
    if kind.startswith("dict"):
        if raw is None:
            return {}
        if not isinstance(raw, dict) or not all(isinstance(k, str) for k in raw):
            raise fail("a mapping of keyword: value")
        return dict(raw)
    if kind.startswith("tuple"):
        item = float if "float" in kind else int
        if not isinstance(raw, list | tuple) or not raw:
            raise fail(f"a list of {item.__name__}s")
        items = [_coerce(key, item.__name__, v, typed) for v in raw]
        return tuple(items)
    raise AssertionError(f"unhandled annotation {kind} for {key}")


def _as_number(raw: Any) -> float | None:
    """Numbers, and strings YAML 1.1 leaves unparsed such as '1e-4'; never booleans."""
    if isinstance(raw, bool):
        return None
    if isinstance(raw, int | float):
        return raw
    if isinstance(raw, str):
        try:
            return float(raw)
        except ValueError:
            return None
    return None


# ---------------------------------------------------------------------------------------------
# presets, files and --set overrides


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


def read_config_files(path: str | Path) -> list[dict[str, Any]]:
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


def read_config_file(path: str | Path) -> dict[str, Any]:
    """Raw values from a YAML config file, or from a run's config.yaml of one agent (a population's
    config.yaml is refused: see :func:`make_configs`)."""
    agents = read_config_files(path)
    if len(agents) > 1:
        raise ConfigError(f"config file {path} holds a population of {len(agents)} agents; "
                          "read it with lunar_dqn.make_configs (lunar-dqn train --config reruns all of them)")
    return agents[0]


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
            coerced = _coerce(key, known[key].type, value, text)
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
        return [_merge([_preset_values(preset or "default"), overrides])]
    agents = read_config_files(config_file)
    if len(agents) > 1 and "seed" in overrides:
        raise ConfigError(f"config file {config_file} holds a population of {len(agents)} agents with their own "
                          "seeds; setting seed would give them all the same one: drop --seed/--set seed")
    configs = []
    for values in agents:
        values = dict(values)
        base = values.pop("preset", None)
        layers = [_preset_values(str(base))] if base is not None else []
        configs.append(_merge([*layers, values, overrides]))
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


def _merge(layers: list[dict[str, Any]]) -> Config:
    merged: dict[str, Any] = {}
    for layer in layers:
        merged = layer_values(merged, layer)
    return Config.from_dict(merged)


def check_population(configs: list[Config]) -> None:
    """Agents of one population must share every field in :data:`SHARED_FIELDS`."""
    if not configs:
        raise ConfigError("a population needs at least one agent")
    first = configs[0]
    for other in configs[1:]:
        for name in SHARED_FIELDS:
            if getattr(other, name) != getattr(first, name):
                raise ConfigError(f"agents of one population must share {name}: "
                                  f"{getattr(first, name)!r} vs {getattr(other, name)!r}")
        if first.budget[0] != other.budget[0]:
            raise ConfigError("agents of one population must all budget in episodes or all in env_steps")


# ---------------------------------------------------------------------------------------------
# what a key means (lunar-dqn config explain)


def key_help() -> dict[str, str]:
    """Each config key's one-line help: the ``help`` of its field in :class:`Config`."""
    return {f.name: str(f.metadata.get("help", "")) for f in fields(Config)}


def unused_keys(config: Config) -> dict[str, str]:
    """The keys whose value does nothing under ``config``, each with the reason, e.g.
    ``{"epsilon_decay": "epsilon_schedule is linear"}``."""
    unused: dict[str, str] = {}
    if config.epsilon_schedule == "linear":
        unused["epsilon_decay"] = "epsilon_schedule is linear"
        if config.epsilon_steps is not None:
            unused["epsilon_fraction"] = "epsilon_steps is set (ε falls over env steps, not a fraction of the budget)"
    else:
        unused["epsilon_fraction"] = f"epsilon_schedule is {config.epsilon_schedule}, not linear"
        unused["epsilon_steps"] = f"epsilon_schedule is {config.epsilon_schedule}, not linear"
    if not config.stop_when_solved:
        for key in ("solve_threshold", "confirm_episodes", "ship_first_solved", "confirm_margin"):
            unused[key] = "stop_when_solved is false"
    if config.target_update == 0:
        no_target = "target_update is 0 (no target network: the online net bootstraps)"
        unused["target_tau"] = no_target
        unused["double_dqn"] = no_target
    unused["env_steps" if config.episodes is not None else "episodes"] = (
        "the budget is " + ("episodes" if config.episodes is not None else "env_steps"))
    if config.eval_every == 0:
        for key in ("eval_episodes", "keep_best", "capture_video", "stop_when_solved"):
            unused[key] = "eval_every is 0 (no periodic evaluations)"
    if not config.capture_video:
        unused["video_every"] = "capture_video is false"
    if config.learning_rate_schedule == "constant":
        unused["learning_rate_floor"] = "learning_rate_schedule is constant"
    if config.replay == "uniform":
        for key in ("priority_alpha", "priority_beta", "priority_eps"):
            unused[key] = "replay is uniform"
    return unused


def explain(config: Config, key: str | None = None) -> list[tuple[str, Any, str, str | None]]:
    """``(key, value, help, why unused or None)`` for every key of ``config``, or for ``key`` only
    (a :class:`ConfigError` naming the closest key if it is none)."""
    helps, unused, values = key_help(), unused_keys(config), config.to_dict()
    if key is not None and key not in helps:
        close = difflib.get_close_matches(key, list(helps), n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise ConfigError(f"unknown config key {key!r}{hint}; lunar-dqn config explain lists them all")
    keys = [key] if key is not None else list(helps)
    return [(k, values.get(k), helps[k], unused.get(k)) for k in keys]


def regime(config: Config) -> str:
    """One line on how much learning each env step buys: the replay ratio and its parts."""
    c = config
    per_tick = c.gradient_steps * c.num_envs / c.train_every
    return (f"replay ratio: {c.gradient_steps} gradient step(s) x batch {c.batch_size} every {c.train_every} env "
            f"step(s) = {c.replay_ratio:g} sampled transitions per env step; with num_envs {c.num_envs} a tick "
            f"is {c.num_envs} env step(s) per agent and takes {per_tick:g} gradient step(s) on average")
