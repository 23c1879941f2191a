"""The schema: every config key with its type, default, one-line help, valid values and whether
the agents of one population must share it, in one :class:`Config` field each; the rules that
take two keys (:meth:`Config.validate`) and the population's (:func:`check_population`).

The dataclass defaults below *are* the ``default`` preset (one place for each default); every
other preset in ``presets/*.yaml`` lists only what it changes. Names follow the paper where it
has one (α → ``learning_rate``, γ → ``gamma``, ε_decay → ``epsilon_decay``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

from lunar_dqn.config.checks import POSITIVE, Range, at_least, check, check_ranges, coerce_values, interval, one_of
from lunar_dqn.errors import ConfigError

EPSILON_SCHEDULES = ("per_episode", "per_step", "linear")
LEARNING_RATE_SCHEDULES = ("constant", "linear", "cosine")
LOSSES = ("mse", "huber")
TRUNCATIONS = ("bootstrap", "terminal")
REPLAYS = ("uniform", "prioritized")
DEVICES = ("auto", "cpu", "cuda")
COMPILE_MODES = ("auto", "on", "off")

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


def key(default: Any, help: str, valid: Range | None = None, shared: bool = False) -> Any:
    """One config key's field: its ``default``, its one-line ``help`` (``lunar-dqn config
    explain``), its ``valid`` values (None: any value of its type) and whether the agents of one
    population must all have the same value (``shared``: it fixes a tensor shape or a code path)."""
    kind = {"default_factory": dict} if default == {} else {"default": default}
    return field(**kind, metadata={"help": help, "valid": valid, "shared": shared})


@dataclass(frozen=True)
class Config:
    """Every hyperparameter of one agent. Built only through :func:`make_config` or
    :meth:`Config.from_dict`, which validate; units are given per field."""

    # environment
    env_id: str = key("LunarLander-v3", "Gymnasium env id (discrete actions, vector observation)", Range(bool, "a Gymnasium id such as LunarLander-v3"), shared=True)
    env_kwargs: dict[str, Any] = key({}, "keyword arguments for gymnasium.make, e.g. gravity, enable_wind, wind_power, turbulence_power", shared=True)
    seed: int = key(0, "seed of this agent: initial weights, exploration, replay sampling, env resets", at_least(0, "a non-negative integer"))
    num_envs: int = key(8, "environments each agent steps at once (E); every count in env steps (budget, learning_starts, train_every, target_update, eval_every, ε) counts all of them", Range(lambda v: 1 <= v <= 256, "an integer from 1 to 256"), shared=True)
    # network and optimizer
    hidden_sizes: tuple[int, ...] = key((64, 64), "hidden layer widths (ReLU between layers)", Range(lambda v: all(h >= 1 for h in v), "a list of positive widths, e.g. [256, 128]"), shared=True)
    layer_norm: bool = key(True, "LayerNorm (learned gain and shift) before each hidden ReLU", shared=True)
    dueling: bool = key(True, "dueling head: the last layer gives V(s) and A(s, ·), Q = V + A − mean A", shared=True)
    learning_rate: float = key(2.8338929711715878e-3, "Adam step size α (at the start, under a schedule)", interval("(0, 1)"))
    learning_rate_schedule: str = key("constant", "constant, linear or cosine: α over the budget, from learning_rate to learning_rate × learning_rate_floor", one_of(LEARNING_RATE_SCHEDULES))
    learning_rate_floor: float = key(0.1, "the schedule's last α as a fraction of learning_rate", interval("(0, 1]"))
    adam_betas: tuple[float, float] = key((0.9, 0.999), "Adam (β1, β2)", Range(lambda v: len(v) == 2 and all(0 <= b < 1 for b in v), "two numbers in [0, 1), e.g. [0.9, 0.999]"))
    adam_eps: float = key(1e-8, "Adam ε", interval("(0, 1)"))
    # Q-learning
    gamma: float = key(0.99, "discount factor γ", interval("[0, 1]"))
    epsilon_schedule: str = key("linear", "per_episode (paper's code), per_step (paper's text) or linear", one_of(EPSILON_SCHEDULES), shared=True)
    epsilon_start: float = key(1.0, "ε_start", interval("[0, 1]"))
    epsilon_min: float = key(0.1, "ε_min (floor)", interval("[0, 1]"))
    epsilon_decay: float = key(0.998, "ε_decay: factor per episode or per step (exponential schedules)", interval("(0, 1]"))
    epsilon_fraction: float = key(0.15, "linear schedule: fraction of the budget over which ε falls to ε_min (when epsilon_steps is null)", interval("(0, 1]"))
    epsilon_steps: int | None = key(16_000, "linear schedule: env steps over which ε falls to ε_min (all of an agent's envs counted), whatever the budget; null = epsilon_fraction of the budget", at_least(1, "a positive number of env steps, or null for epsilon_fraction of the budget"))
    memory_size: int = key(50_000, "replay memory capacity (transitions)", at_least(1), shared=True)
    batch_size: int = key(64, "replay sample size per gradient step", shared=True)
    learning_starts: int = key(1_000, "env steps (transitions stored) before learning starts")
    train_every: int = key(8, "environment steps between learning phases", at_least(1))
    gradient_steps: int = key(3, "gradient steps per learning phase", at_least(1))
    n_step: int = key(2, "n-step returns: the target sums n discounted rewards, then bootstraps with γⁿ; 1 = the paper's one-step target", Range(lambda v: 1 <= v <= 100, "an integer from 1 (one-step targets) to 100"), shared=True)
    replay: str = key("uniform", "uniform, or prioritized (Schaul et al. 2016, proportional): sample by (|TD error| + priority_eps)^priority_alpha, weight by importance", one_of(REPLAYS), shared=True)
    priority_alpha: float = key(0.6, "prioritized replay: α, how much priorities count (0 = uniform)", interval("[0, 1]"), shared=True)
    priority_beta: float = key(0.4, "prioritized replay: β of the importance weights at the start, annealed to 1 over the budget", interval("[0, 1]"), shared=True)
    priority_eps: float = key(1e-6, "prioritized replay: ε added to |TD error|, so that no transition's priority is 0", POSITIVE, shared=True)
    target_update: int = key(1250, "env steps between target syncs; 0 = no target network (bootstrap from the online net)", at_least(0, "0 (no target network) or a period in env steps"))
    target_tau: float = key(1.0, "1.0 = hard copy; below 1 = Polyak averaging at each sync", interval("(0, 1]"))
    double_dqn: bool = key(True, "choose a' with the online net, value it with the target net", shared=True)
    loss: str = key("huber", "mse or huber (δ = 1)", one_of(LOSSES), shared=True)
    divergence_loss: float = key(1e10, "a TD loss above this (or not finite) marks the agent diverged: it stops learning", POSITIVE)
    max_grad_norm: float = key(10.0, "per-agent gradient norm clip; 0 = none", at_least(0, "0 (no clipping) or positive"))
    truncation: str = key("bootstrap", "time limit: bootstrap through it, or treat as terminal (old gym)", one_of(TRUNCATIONS), shared=True)
    # budget and stop rules
    episodes: int | None = key(None, "budget in episodes (exactly one of episodes, env_steps)", at_least(1))
    env_steps: int | None = key(200_000, "budget in environment steps", at_least(1))
    stop_mean_reward: float | None = key(None, "stop once the 100-episode training mean reaches this (paper's early stop); null = never")
    stop_when_solved: bool = key(True, "stop an agent once a periodic evaluation reaches solve_threshold and a confirmation of confirm_episodes greedy episodes on other fresh seeds agrees; the confirmed weights are saved and tested (the budget becomes a cap; with eval_every 0 nothing stops it)", shared=True)
    solve_threshold: float | None = key(None, "the mean reward that counts as solved (landed) for stop_when_solved; null = the env's reward_threshold (200 for LunarLander)")
    confirm_episodes: int = key(100, "greedy episodes of the confirmation stop_when_solved asks for, on seeds that no evaluation, test or training uses", at_least(1), shared=True)
    confirm_margin: float = key(20.0, "the confirmation must reach solve_threshold plus this margin (a 100-episode mean's standard error is about 10 on LunarLander), so that a lander just under the threshold is less often let through", at_least(0, "0 or a positive reward margin, e.g. 20"))
    ship_first_solved: bool = key(False, "a population as insurance: the first agent confirmed solved ends the whole run and is the one tested; the others stop untested (needs stop_when_solved; train --until-first-solved)", shared=True)
    # evaluation, test, checkpoints
    eval_every: int = key(10_000, "env steps between greedy evaluations; 0 = none", at_least(0, "0 (off) or positive"), shared=True)
    eval_episodes: int = key(30, "episodes per periodic evaluation", at_least(1), shared=True)
    keep_best: bool = key(True, "test and save the weights of the best periodic evaluation (its seeds are disjoint from the test's), not the last", shared=True)
    eval_average: float = key(0.002, "evaluation weights: a Polyak average of the online weights, ē ← ē + rate·(θ − ē) per gradient step, evaluated, tested and saved in place of θ; 0 = θ itself", interval("[0, 1)", "in [0, 1): 0 = evaluate the online weights, e.g. 0.005 for an average over about 200 steps"))
    eval_epsilon: float = key(0.0, "ε used by evaluations and the final test", interval("[0, 1]"), shared=True)
    test_trials: int = key(10, "final test: number of trials", at_least(1), shared=True)
    test_episodes: int = key(100, "final test: episodes per trial", at_least(1), shared=True)
    capture_video: bool = key(False, "record a greedy episode to videos/ every video_every evaluations", shared=True)
    video_every: int = key(1, "evaluations between videos (with capture_video)", at_least(1), shared=True)
    checkpoint_every: int = key(50, "episodes between checkpoints (also at exit); 0 = at exit only", at_least(0, "0 (off) or positive"), shared=True)
    device: str = key("auto", "cpu, cuda or auto (CPU for small networks)", one_of(DEVICES), shared=True)
    compile: str = key("auto", "torch.compile the gradient step: on, off, or auto (on where it works and the budget repays the compile)", one_of(COMPILE_MODES), shared=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Config:
        """Build and validate from a mapping of field name to value (unknown keys rejected)."""
        config = cls(**coerce_values({f.name: f for f in fields(cls)}, data))
        config.validate()
        return config

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first invalid value and what it takes: each key's
        :class:`Range`, then the rules that take two keys."""
        check_ranges(self)
        c = self
        check(c.epsilon_min <= c.epsilon_start, "epsilon_min", c.epsilon_min, f"at most epsilon_start ({c.epsilon_start})")
        check(1 <= c.batch_size <= c.memory_size, "batch_size", c.batch_size, f"between 1 and memory_size ({c.memory_size})")
        check(c.batch_size <= c.learning_starts, "learning_starts", c.learning_starts, f"at least batch_size ({c.batch_size})")
        if (c.episodes is None) == (c.env_steps is None):
            raise ConfigError("set exactly one budget: episodes or env_steps (set the other to null), "
                              f"got episodes={c.episodes}, env_steps={c.env_steps}")
        if c.ship_first_solved and not c.stop_when_solved:
            raise ConfigError("ship_first_solved ends a run at its first confirmed solve: set stop_when_solved: true "
                              "as well, or ship_first_solved: false")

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


# Fields that fix tensor shapes or code paths: every agent of one population must share them.
# Every other field is a number (or a seed) and may differ between agents.
SHARED_FIELDS = tuple(f.name for f in fields(Config) if f.metadata["shared"])


def check_population(configs: Sequence[Config]) -> None:
    """Agents of one population must share every field in :data:`SHARED_FIELDS` and the kind of
    their budget."""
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
