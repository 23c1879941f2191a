"""The training loop: K agents stepping in lockstep, one code path for one agent or many.

:func:`lunar_dqn.apps.train.train` and :func:`~lunar_dqn.apps.train.resume` are the entry points; this module
is the loop they (and each worker process of :mod:`lunar_dqn.jobs.shares`) run.

Each tick, every active agent steps each of its E envs once (``num_envs``; one batched forward
pass picks all K × E actions), stores the E transitions in its own memory, and takes the
gradient steps of every learning phase its env steps passed (one batched learner step for all
agents due). Every period (``train_every``, ``target_update``, ``eval_every``, the budget, ε) is
in the agent's env steps, all its envs counted, so a tick of E steps is due for what any of
those steps would have been due for. Budgets, stop rules, evaluations and divergence are per
agent; an agent that is done simply stops stepping while the others go on.
"""

from __future__ import annotations

import signal
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lunar_dqn.config import Config
from lunar_dqn.core import runtime, stopping
from lunar_dqn.core.devices import flush_denormals, release_free_memory, resolve_device
from lunar_dqn.core.envs import TrainEnvs
from lunar_dqn.core.exploration import Explorer
from lunar_dqn.core.learner import Learner, done_flags
from lunar_dqn.core.policy import Policy
from lunar_dqn.core.stats import MEAN_WINDOW
from lunar_dqn.errors import RunDirError
from lunar_dqn.io import rundir
from lunar_dqn.io.run_logs import RunLogs
from lunar_dqn.training import compiling
from lunar_dqn.training.population import build, make_replay
from lunar_dqn.training.progress import Progress, ProgressFn, RunClock, Throttle, test_reporter
from lunar_dqn.training.scoring import EvaluationFn, Scoring
from lunar_dqn.training.train_state import TrainState, load_training, save_training

BUILDING_NOTE = "building the compiled step (first time 10–60 s, cached after)"


@dataclass
class TrainResult:
    """What :func:`train` returns; the same numbers are in the run directory's files."""

    run_dir: Path
    configs: list[Config]
    tests: list[dict[str, Any] | None]  # per agent (None: diverged, stopped by on_evaluation, interrupted)
    diverged: list[bool]
    interrupted: bool
    env_steps: list[int]
    episodes: list[int]
    wall_s: float
    notes: list[str] = field(default_factory=list)
    compile_s: float = 0.0   # seconds spent building the compiled step (part of wall_s)
    resumed_from: list[int] = field(default_factory=list)  # per agent: env steps at this call's start (0: fresh)


# test.json's per-agent keys that are bookkeeping, not the test summary that TrainResult.tests holds
ENTRY_KEYS = ("agent", "seed", "diverged", "episodes", "env_steps", "tested_weights", "tested_env_step", "stopped",
              "stop_reason", "confirm_mean")


def result_from_test(run_dir: Path, configs: list[Config]) -> TrainResult:
    """The :class:`TrainResult` of a finished run, from its test.json."""
    test = rundir.read_test(run_dir)
    agents = test["agents"]
    tests = [{k: v for k, v in a.items() if k not in ENTRY_KEYS} if "rewards" in a else None for a in agents]
    env_steps = [int(a["env_steps"]) for a in agents]
    return TrainResult(run_dir, configs, tests, [bool(a["diverged"]) for a in agents], False, env_steps,
                       [int(a["episodes"]) for a in agents], float(test["wall_s"]), resumed_from=env_steps)


TRIM_EVERY = 100  # ticks between returning the C heap's free pages to the OS


class Trainer:
    """The state of one population's training and the loop that advances it."""

    def __init__(self, configs: list[Config], run_dir: Path, fresh: bool,
                 on_evaluation: EvaluationFn | None = None, progress: ProgressFn | None = None):
        """``configs`` are read once, into a :class:`~lunar_dqn.training.population.Population` (the env is
        probed before anything is written); ``progress`` hears of the compiled step's build (phase
        "compile") before it starts; the same callback goes to :meth:`run`."""
        pop = self.population = build(configs)
        self.configs = list(configs)
        self.run_dir = run_dir
        k = self.k = pop.k
        self.device, self.device_note = resolve_device(pop.device, pop.layout.sizes[1:-1], k)  # hidden widths
        runtime.apply_threads()
        self.compiled, self.compile_note = compiling.resolve_compile(pop.compile, self.device)
        self.fresh = fresh
        self.learner = Learner(pop.layout, pop.learner, self.device, compiling.step_function(self.compiled))
        self.acting = Policy(self.learner.theta, pop.layout, self.configs)  # views the live θ
        self.num_envs = pop.num_envs
        self.memory = make_replay(pop.replay, pop.obs_dim, self.device)
        self.explore = Explorer(pop.epsilon, pop.seeds, pop.n_actions)
        self.budget, self.phases = pop.budget, pop.phases
        self.compile_s = self._build(progress) if self.compiled else 0.0
        self.state = TrainState.new(k)  # the counters: with the tensors and the env pool, the whole state
        self.clock = RunClock()
        self.scoring = Scoring(pop.scoring, self.configs, run_dir, self.learner, self.device, on_evaluation)
        # one process: a second for half the training envs measured 0.89x at E = 8 and 0.98-1.00x at
        # E = 16-32 (docs/benchmarks.md, "Both cores for one training"); the evaluations and the test use it
        self.envs = TrainEnvs(pop.env_id, pop.env_kwargs, pop.seeds.tolist(), pop.num_envs)
        self._stop_signal: int | None = None

    def _build(self, progress: ProgressFn | None) -> float:
        """Build the compiled step now (:func:`compiling.build_step`; under ``compile: auto`` a build
        that fails runs eager, with a note), said first through ``progress`` (a wait of 10-60 s on
        a cold cache); seconds it took."""
        if progress is not None:
            progress(Progress(total_units=self.budget.total, unit=self.budget.unit, phase="compile",
                              note=BUILDING_NOTE, agents=self.k))
        seconds, note = compiling.build_step(self.learner, self.memory, self.population.compile)
        if note:
            self.compiled, self.compile_note = False, note
        return seconds

    def run(self, progress: ProgressFn | None) -> TrainResult:
        """Train to the budget (or a signal), checkpointing as configured, then test."""
        with flush_denormals():
            try:
                return self._run(progress)
            finally:  # after a crash or a refusal too: no helper process outlives the run
                self.scoring.close()
                self.envs.close()

    def _run(self, progress: ProgressFn | None) -> TrainResult:
        if self.fresh:
            rundir.save_configs(self.run_dir, self.configs)
            self.logs = RunLogs(self.run_dir, self.k)
            for slot in range(self.k * self.num_envs):
                self.envs.start(slot)
        else:
            self._restore()
        resumed_from = [0] * self.k if self.fresh else self.state.env_steps.tolist()
        self.clock.offset += self.compile_s  # building the compiled step is part of the wall time (wall_s)
        self.logs.open_events(purge_step=int(self.state.env_steps.max()) or None)
        handlers = stopping.catch_signals(self._on_signal)
        self.clock.start(int(self.state.env_steps.sum()))
        throttle = Throttle()
        ticks = 0
        try:
            while self.state.active.any() and self._stop_signal is None:
                self._tick()
                ticks += 1
                self._between_ticks(ticks, progress, throttle)
            interrupted = bool(self.state.active.any())  # a signal stopped agents that had steps left
            self._checkpoint()
        finally:
            for sig, handler in handlers.items():
                signal.signal(sig, handler)
        tests: list[dict[str, Any] | None] = [None] * self.k
        if not interrupted:
            spec = self.population.scoring
            report = test_reporter(progress, self._progress(),
                                   spec.test_trials * spec.test_episodes * int((~self.learner.diverged).sum()))
            reasons = self.state.stop_reasons(self.budget, self.learner.diverged, self.population.ship_first_solved)
            tests = self.scoring.final(self.state, self.clock.wall_s, reasons, report)
        self.logs.close()
        self.envs.close()  # the evaluator (and its helper process) is closed by run(), however _run ends
        notes = [note for note in (self.device_note, self.compile_note) if note]
        return TrainResult(self.run_dir, self.configs, tests, self.learner.diverged.tolist(), interrupted,
                           self.state.env_steps.tolist(), self.state.episodes.tolist(),
                           self.clock.wall_s(), notes, self.compile_s, resumed_from)

    def _tick(self) -> None:
        """One step of each env of every active agent, then learning, syncs and bookkeeping:
        array operations but for the env steps themselves and the episodes that ended."""
        e = self.num_envs
        left = self.budget.steps_left(self.state.env_steps) if e > 1 else None  # E = 1: the tick's end cuts
        slots = live_slots(self.state.active, e, left)           # (J,) slot k·E + e
        obs = self.envs.obs.copy()                               # (K·E, obs_dim)
        greedy = self.acting.greedy(obs.reshape(self.k, e, -1))  # (K, E), of the online weights
        counters = self.state.env_steps[:, None] + np.arange(e)        # (K, E): the agent's step of each env
        actions, epsilon = self.explore(greedy, self.state.episodes, counters)
        actions = actions.reshape(-1)[slots]
        next_obs, rewards, terminated, truncated = self.envs.step(slots, actions)
        ended = terminated | truncated
        self.memory.add(slots, obs[slots], actions, rewards, next_obs,
                        done_flags(terminated, truncated, self.population.truncation), ended)
        before = self.state.env_steps.copy()
        self.state.env_steps += np.bincount(slots // e, minlength=self.k)
        learned = self._learn(before)
        self.learner.sync_target(self.state.active & self.learner.due_for_sync(self.state.env_steps, before))
        if learned:  # only a gradient step can mark an agent diverged
            self.state.active &= ~self.learner.diverged
        for slot in slots[ended].tolist():
            k = slot // e
            if self.state.active[k]:
                self._end_episode(slot, float(epsilon.reshape(-1)[slot]))
        self.scoring.periodic(self.state, before, self.logs, self.clock.wall_s)
        if self.population.ship_first_solved and (self.state.solved_step >= 0).any():  # one landed: others untested
            self.state.stopped |= self.state.active
            self.state.active[:] = False
        if not self.budget.by_episodes:
            self.state.active &= self.state.env_steps < self.budget.limit

    def _between_ticks(self, ticks: int, progress: ProgressFn | None, throttle: Throttle) -> None:
        """Housekeeping after tick number ``ticks``: free memory, the steps/s scalar, the progress
        record (about twice a second), and a checkpoint every ``checkpoint_every`` episodes of any agent
        since the last (:meth:`TrainState.checkpoint_due`)."""
        if ticks % TRIM_EVERY == 0:
            release_free_memory()
        if ticks % 1000 == 0:
            rate = self.clock.rate(int(self.state.env_steps.sum()))
            self.logs.scalar("charts/steps_per_second", rate, int(self.state.env_steps.max()))
        if progress is not None and throttle.ready():
            progress(self._progress())
        if self.state.checkpoint_due(self.population.checkpoint_every):
            self._checkpoint()

    def _learn(self, before: np.ndarray) -> bool:
        """The gradient steps of the learning phases each agent's env steps passed this tick (from
        ``before`` ``(K,)``, :class:`~lunar_dqn.training.budget.Phases`); whether any agent learned (only
        then can one diverge)."""
        mask = self.phases.due(self.state.env_steps, before, self.state.active, self.memory.count)  # (G, K)
        if mask is None:
            return False
        # all of this tick's batches at once: step g of agent k draws with counter updates[k] + g
        done = self.budget.fraction(self.state.episodes, self.state.env_steps)  # (K,)
        sample = self.memory.sample(self.state.updates + np.arange(len(mask))[:, None], done)
        self.state.updates += mask.sum(axis=0)
        self.learner.set_learning_rates(done)
        loss, td_errors = self.learner.learn(sample.batch, mask)  # (G, K), (G, K, B)
        self.memory.update(sample.indices, td_errors, mask)
        ok = np.isfinite(loss)
        self.state.loss_sum += np.where(ok, loss, 0.0).sum(axis=0)
        self.state.loss_n += ok.sum(axis=0)
        return True

    def _end_episode(self, slot: int, epsilon: float) -> None:
        """Log the episode that ended in ``slot`` (env e of agent k), then start the agent's next
        one there, unless the agent is done."""
        k, env = divmod(slot, self.num_envs)
        reward, length = float(self.envs.ret[slot]), int(self.envs.length[slot])
        episode, mean100, loss = self.state.end_episode(k, reward)
        self.logs.episode([k, episode, int(self.state.env_steps[k]), reward, length, epsilon, loss, env,
                           round(self.clock.wall_s(), 3)], mean100)
        if self.budget.by_episodes and self.state.episodes[k] >= self.budget.limit[k]:
            self.state.active[k] = False
        elif len(self.state.recent[k]) >= MEAN_WINDOW and mean100 >= self.population.stop_at[k]:
            self.state.active[k] = False
        else:
            self.envs.start(slot)

    def _progress(self) -> Progress:
        epsilon = self.explore.schedule(self.state.episodes, self.state.env_steps)
        return self.state.progress(self.budget, epsilon, self.clock.rate(int(self.state.env_steps.sum())))

    def _checkpoint(self) -> None:
        self.state.checkpointed_at = self.state.episodes.copy()
        flat = {**self.envs.state(self.state.active), "wall_s": self.clock.wall_s(), **self.logs.checkpoint()}
        save_training(self.run_dir, self.state, self.learner, self.memory, self.scoring.best_theta, self.compiled, flat)

    def _restore(self) -> None:
        self.state, saved = load_training(self.run_dir, self.learner, self.memory, self.scoring.best_theta, self.k)
        if saved.get("compiled", False) != self.compiled:  # resume exactly: the checkpoint's way of stepping
            self.compiled, self.compile_note = bool(saved.get("compiled", False)), ""
            seconds, problem = compiling.step_as_saved(self.compiled, self.learner, self.memory,
                                                       self.population.compile)
            self.compile_s += seconds
            if problem:
                raise RunDirError(f"{self.run_dir} was trained with a compiled gradient step, but {problem}; "
                                  "resume it where torch.compile works")
        self.clock.offset = float(saved["wall_s"])
        self.logs = RunLogs(self.run_dir, self.k, saved)
        self.envs.restore(saved, self.state.active, self.state.episodes)

    def _on_signal(self, signum: int, _frame: Any) -> None:
        """SIGINT/SIGTERM: a flag the loop checks between ticks (then it checkpoints); the front end
        says at once that it heard (:mod:`lunar_dqn.core.stopping`)."""
        self._stop_signal = signum
        stopping.requested(signum)


def live_slots(active: np.ndarray, num_envs: int, steps_left: np.ndarray | None) -> np.ndarray:
    """The slots ``k·E + e`` that step this tick ``(J,)``, ascending: every env of each ``active``
    agent ``(K,)``, but no more than its ``steps_left`` ``(K,)`` (None: no limit in env steps)."""
    if num_envs == 1:
        return np.nonzero(active)[0]
    envs = np.where(active, num_envs, 0)
    if steps_left is not None:
        envs = np.minimum(envs, steps_left)
    return np.flatnonzero(np.arange(num_envs) < envs[:, None])  # row-major (K, E)
