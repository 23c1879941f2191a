"""How a training is scored: its periodic greedy evaluations and its final test.

Every ``eval_every`` env steps an agent plays ``eval_episodes`` greedy episodes on the evaluation
seeds; the best of these keeps its weights (``keep_best``), a video is recorded now and then, and
``on_evaluation`` (the tuner's pruner) may stop agents. With ``stop_when_solved`` an evaluation
that reaches the solve threshold is confirmed on ``confirm_episodes`` other fresh episodes
(:func:`~lunar_dqn.core.evaluate.confirm_seeds`); where the confirmation agrees, the agent stops and
its confirmed weights are the ones saved and tested. At the end the model file gets the tested
weights (the best evaluation's, or the last), the paper's test plays them on the test seeds, and
test.json and the learning curve are written. One env pool (:class:`~lunar_dqn.core.evaluate.Evaluator`)
plays both, started on the first evaluation.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lunar_dqn.config import Config
from lunar_dqn.core.evaluate import Evaluator, confirm_seeds, eval_seeds, in_flight, run_test
from lunar_dqn.core.learner import Learner
from lunar_dqn.core.policy import Policy
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import save_model
from lunar_dqn.io.run_logs import RunLogs
from lunar_dqn.training.train_state import TrainState

# on_evaluation(agents (n,), env_steps (n,), means (n,)) -> agents to stop, or None. Called after
# each periodic evaluation with the agents just evaluated and their greedy mean returns; a stopped
# agent takes no more steps and is not tested (its test entry is None), while the others go on
# exactly as if it were still there (pruning, e.g. by lunar_dqn.apps.tune).
EvaluationFn = Callable[[np.ndarray, np.ndarray, np.ndarray], "Sequence[int] | np.ndarray | None"]


# Why an agent's training ended, as test.json's ``stop_reason`` says it.
STOP_REASONS = {
    "solved": "a periodic evaluation reached the solve threshold and its confirmation agreed (stop_when_solved)",
    "budget": "its budget (episodes or env_steps) was spent",
    "mean_reward": "its 100-episode training mean reached stop_mean_reward",
    "diverged": "its TD loss stopped being finite (or passed divergence_loss)",
    "pruned": "an on_evaluation hook stopped it (the tuner's pruner); it is not tested",
    "outrun": "another agent of its population was confirmed solved first (ship_first_solved); it is not tested",
}


@dataclass(frozen=True, eq=False)
class ScoringSpec:
    """What scoring takes (the builder, :func:`lunar_dqn.training.population.scoring_spec`, reads it off the
    configs): the env, the periodic evaluations (every ``eval_every`` env steps, 0: none), the solve
    confirmation (``solve_at``, ``confirm_at`` ``(K,)``: NaN where ``stop_when_solved`` is off), the
    videos and the final test."""

    env_id: str
    env_kwargs: dict[str, Any]
    seeds: np.ndarray            # (K,) for test.json
    eval_every: int
    eval_episodes: int
    eval_epsilon: float
    stop_when_solved: bool
    solve_at: np.ndarray         # (K,) an evaluation mean that asks for a confirmation
    confirm_at: np.ndarray       # (K,) a confirmation mean that agrees
    confirm_episodes: int
    capture_video: bool
    video_every: int             # evaluations between videos
    keep_best: bool
    test_trials: int
    test_episodes: int


class Scoring:
    """The evaluations and the test of one population of ``len(spec.seeds)`` agents whose weights
    are ``learner``'s; ``best_theta`` ``(K, P)`` holds each agent's best evaluated weights so far.
    ``configs`` go into the model file and its policies as they are (nothing here reads them)."""

    def __init__(self, spec: ScoringSpec, configs: Sequence[Config], run_dir: Path, learner: Learner,
                 device: torch.device, on_evaluation: EvaluationFn | None = None):
        self.spec, self.configs, self.run_dir, self.learner, self.device = spec, list(configs), run_dir, learner, device
        self.k = len(spec.seeds)
        self.on_evaluation = on_evaluation
        self.best_theta = learner.theta.detach().clone()
        self._evaluator: Evaluator | None = None

    @property
    def evaluator(self) -> Evaluator:
        if self._evaluator is None:
            spec = self.spec
            parallel = in_flight(max(spec.eval_episodes, spec.test_episodes))
            self._evaluator = Evaluator(spec.env_id, spec.env_kwargs, self.k, parallel)
        return self._evaluator

    def close(self) -> None:
        """Stop the env pool (and its helper process); a later evaluation starts another."""
        if self._evaluator is not None:
            self._evaluator.close()
            self._evaluator = None

    def periodic(self, state: TrainState, before: np.ndarray, logs: RunLogs, wall_s: Callable[[], float]) -> None:
        """Evaluate the agents whose env steps passed a multiple of ``eval_every`` since ``before``
        ``(K,)``; log each, keep the best's weights, maybe record a video, ask ``on_evaluation``.
        ``wall_s()``: the run's seconds so far, for the log."""
        spec = self.spec
        if not spec.eval_every:
            return
        due = state.env_steps // spec.eval_every > before // spec.eval_every
        due &= state.active  # agents that stopped this tick are tested at the end instead
        if not due.any():
            return
        due &= ~self.learner.diverged
        if not due.any():
            return
        began = time.monotonic()
        evaluated = Policy(self.learner.evaluated, self.learner.layout, self.configs)
        rewards, _ = self.evaluator.run(evaluated.batched_q, eval_seeds(spec.eval_episodes),
                                        spec.eval_epsilon, self.device, due)
        state.eval_s += time.monotonic() - began
        state.eval_count += 1
        agents = np.nonzero(due)[0]
        if spec.capture_video and state.eval_count % spec.video_every == 0:
            self._video(int(agents[0]), int(state.env_steps[agents[0]]))
        wall = wall_s()
        for k in agents:
            mean, std = float(rewards[k].mean()), float(rewards[k].std())
            logs.evaluation([int(k), int(state.env_steps[k]), int(state.episodes[k]), mean, std,
                             spec.eval_epsilon, round(wall, 3), round(state.eval_s, 3)])
            if mean > state.best_mean[k]:
                state.best_mean[k], state.best_step[k] = mean, int(state.env_steps[k])
                self.best_theta[k] = self.learner.evaluated[k].detach()
        means = rewards[agents].mean(axis=1)  # (n,)
        if spec.stop_when_solved:
            self._confirm(state, agents, means, evaluated, logs)
        if self.on_evaluation is not None:
            stop = self.on_evaluation(agents, state.env_steps[agents].copy(), means)
            for k in [] if stop is None else stop:
                state.active[k] = False
                state.stopped[k] = True

    def _confirm(self, state: TrainState, agents: np.ndarray, means: np.ndarray, evaluated: Policy,
                 logs: RunLogs) -> None:
        """Confirm the ``agents`` ``(n,)`` whose evaluation ``means`` ``(n,)`` reached their solve
        threshold on the confirmation seeds; stop each one whose confirmation agrees (reaches the
        threshold plus its ``confirm_margin``), its evaluated weights kept as the ones to save and
        test (as its best evaluation's)."""
        proposed = means >= self.spec.solve_at[agents]
        reached, evaluated_means = agents[proposed], means[proposed]
        if not len(reached):
            return
        began = time.monotonic()
        wanted = np.zeros(self.k, bool)
        wanted[reached] = True
        rewards, _ = self.evaluator.run(evaluated.batched_q, confirm_seeds(self.spec.confirm_episodes),
                                        self.spec.eval_epsilon, self.device, wanted)
        state.eval_s += time.monotonic() - began
        for k, evaluation in zip(reached.tolist(), evaluated_means.tolist(), strict=True):
            confirmed, step = float(rewards[k].mean()), int(state.env_steps[k])
            logs.scalar(logs.tag("confirm_mean_reward", k), confirmed, step)
            if confirmed < self.spec.confirm_at[k]:
                continue
            state.solved_step[k], state.solved_mean[k] = step, confirmed
            state.best_mean[k], state.best_step[k] = evaluation, step
            self.best_theta[k] = self.learner.evaluated[k].detach()
            state.active[k] = False
            logs.scalar(logs.tag("solved", k), 1.0, step)

    def _video(self, k: int, env_steps: int) -> None:
        """A greedy episode of agent ``k`` as it is now, to videos/agent<k>-step<env_steps>.mp4."""
        from lunar_dqn.io.render import record

        folder = self.run_dir / rundir.VIDEOS
        folder.mkdir(exist_ok=True)
        policy = Policy(self.learner.evaluated[k:k + 1].detach().cpu().clone(), self.learner.layout,
                        [self.configs[k]])
        record(policy, folder / f"agent{k}-step{env_steps:08d}.mp4", episodes=1, overwrite=True)

    def final(self, state: TrainState, wall_s: Callable[[], float], reasons: Sequence[str],
              on_test_episode: Callable[[int, int], None] | None = None) -> list[dict[str, Any] | None]:
        """Model file, the paper's test for every agent that did not diverge, test.json, plot;
        each agent's test summary (None where it was not tested). ``reasons`` ``(K,)``: why each
        agent stopped (:data:`STOP_REASONS`), for test.json."""
        spec, k_all = self.spec, self.k
        solved = state.solved_step >= 0
        use_best = ((state.best_step >= 0) & spec.keep_best) | solved
        tested = torch.where(torch.as_tensor(use_best, device=self.device).view(-1, 1), self.best_theta,
                             self.learner.evaluated.detach())
        save_model(self.run_dir / rundir.MODEL, tested, self.learner.layout.sizes, self.configs)
        ok = ~self.learner.diverged & ~state.stopped
        q_fn = Policy(tested, self.learner.layout, self.configs).batched_q
        tests = run_test(self.evaluator, q_fn, spec.test_trials, spec.test_episodes,
                         spec.eval_epsilon, 0, self.device, ok, on_test_episode) if ok.any() else [None] * k_all
        agents = []
        for k, test in enumerate(tests):
            entry = {"agent": k, "seed": int(spec.seeds[k]), "diverged": bool(self.learner.diverged[k]),
                     "episodes": int(state.episodes[k]), "env_steps": int(state.env_steps[k]),
                     "stop_reason": reasons[k],
                     "tested_weights": (f"confirmed solved (env step {state.solved_step[k]}, evaluation mean "
                                        f"{state.best_mean[k]:.1f}, confirmation mean {state.solved_mean[k]:.1f} "
                                        f"over {spec.confirm_episodes} other episodes)") if solved[k]
                     else (f"best periodic evaluation (env step {state.best_step[k]}, "
                           f"mean {state.best_mean[k]:.1f} on evaluation seeds)") if use_best[k]
                     else "last",
                     "tested_env_step": int(state.best_step[k]) if use_best[k] else int(state.env_steps[k])}
            if test is not None:
                entry.update(test)
            if solved[k]:
                entry["confirm_mean"] = float(state.solved_mean[k])
            if state.stopped[k]:
                entry["stopped"] = True
            agents.append(entry)
        test_json = {"wall_s": round(wall_s(), 3), "agents": agents}
        rundir.write_json(self.run_dir / rundir.TEST, test_json)
        from lunar_dqn.io.plots import learning_curve

        learning_curve(self.run_dir / rundir.EPISODES, self.run_dir / rundir.CURVE, test_json)  # not read back
        return tests
