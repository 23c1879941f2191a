"""Named mutations of the core, each run against the tests that should catch it; lists survivors.

Each mutation is (name, file, old text, new text, test files): the old text must occur exactly
once in the file (a mutation whose text is gone, e.g. after a rewrite, is reported as STALE, to be
updated, never silently skipped). The tool copies ``src/`` and ``tests/`` to a temporary folder,
applies one mutation there, runs its tests with that copy first on the path, and restores the
file before the next, so the working tree is never touched. A mutation is KILLED when its tests
fail, SURVIVED when they pass (a gap in the suite: write the test that catches it).
Not part of CI: run it by hand after changing the core or its tests (``make mutants``).

    python tools/mutants.py                  # every mutation
    python tools/mutants.py --list           # their names
    python tools/mutants.py keep_best epsilon_floor   # names (or name prefixes) to run
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mutation:
    name: str
    file: str              # relative to src/lunar_dqn
    old: str               # exact text, once in the file
    new: str
    tests: tuple[str, ...]  # test files (relative to tests/) that should fail
    select: str = ""       # optional pytest -k expression, to run only the tests that should catch it


MUTATIONS = (
    # prioritized.py and the learner's weights: prioritized replay
    Mutation("prioritized_weights_ignored", "core/learner.py", "per, slope = weight * per, weight * slope",
             "per, slope = per, slope", ("test_prioritized.py",), "weighted"),
    Mutation("prioritized_priorities_never_updated", "core/prioritized.py",
             "self.sums.set(agent, indices[take], priority ** self.alpha)",
             "self.sums.set(agent, indices[take], self.max_priority[agent] ** self.alpha)",
             ("test_prioritized.py",), "probabilities or priority"),
    Mutation("prioritized_weights_without_beta_annealing", "core/prioritized.py",
             "beta = self.beta if fraction is None else self.beta + (1.0 - self.beta) * np.clip(fraction, 0.0, 1.0)",
             "beta = self.beta", ("test_prioritized.py",), "weights"),
    Mutation("prioritized_new_transitions_at_priority_one", "core/prioritized.py",
             "self.sums.set(agent, leaf, self.max_priority[agent] ** self.alpha)",
             "self.sums.set(agent, leaf, np.ones(len(leaf)))", ("test_prioritized.py",), "largest or oldest"),
    # learner.py: TD targets, losses, clipping, Adam, divergence
    Mutation("td_no_discount", "core/learner.py", "return reward + discount * (1.0 - done) * value",
             "return reward + (1.0 - done) * value", ("test_learner.py",)),
    Mutation("td_done_ignored", "core/learner.py", "return reward + discount * (1.0 - done) * value",
             "return reward + discount * value", ("test_learner.py",)),
    Mutation("double_dqn_picks_target_argmax", "core/learner.py", "best = next_q_online.argmax(dim=2, keepdim=True)",
             "best = next_q_target.argmax(dim=2, keepdim=True)", ("test_learner.py",)),
    Mutation("nstep_bootstrap_gamma_not_powered", "core/learner.py",
             "discount = gamma if horizon is None else gamma ** horizon", "discount = gamma",
             ("test_learner.py", "test_nstep.py")),
    Mutation("huber_slope_unclipped", "core/learner.py", "slope = error.clamp(-1.0, 1.0) / batch",
             "slope = error / batch", ("test_learner.py",)),
    Mutation("mse_slope_halved", "core/learner.py", "per, slope = error.square(), error * (2.0 / batch)",
             "per, slope = error.square(), error * (1.0 / batch)", ("test_learner.py",)),
    Mutation("no_gradient_clip", "core/learner.py",
             "clip = torch.where(max_norm > 0, (max_norm / (norm + 1e-6)).clamp(max=1.0), 1.0)",
             "clip = torch.ones_like(norm)", ("test_learner.py",)),
    Mutation("loss_limit_ignored", "core/learner.py",
             "finite = torch.isfinite(loss) & torch.isfinite(norm) & (loss <= hyper[\"loss_limit\"])",
             "finite = torch.isfinite(loss) & torch.isfinite(norm)", ("test_learner.py",)),
    Mutation("diverged_agents_step_again", "core/learner.py", "asked = mask & ~state[\"diverged\"]", "asked = mask",
             ("test_learner.py",)),
    Mutation("done_truncation_always_terminal", "core/learner.py",
             "stop = terminated | (truncated & (truncation == \"terminal\"))", "stop = terminated | truncated",
             ("test_learner.py",)),
    # exploration.py: the three ε schedules
    Mutation("epsilon_floor_dropped", "core/exploration.py",
             "return np.maximum(low, start * decay ** episodes)",
             "return start * decay ** episodes", ("test_exploration.py",)),
    Mutation("per_step_decays_per_episode", "core/exploration.py",
             "return np.maximum(low, start * decay ** steps)",
             "return np.maximum(low, start * decay ** episodes)", ("test_exploration.py",)),
    Mutation("linear_never_floors", "core/exploration.py",
             "return start + (low - start) * np.minimum(progress, 1.0)",
             "return start + (low - start) * progress", ("test_exploration.py",)),
    # memory.py: the ring of env steps and the n-step windows built at sample time
    Mutation("ring_does_not_wrap", "core/memory.py", "t = newest - (newest - idx) % self.ring_capacity",
             "t = idx", ("test_networks_memory.py", "test_nstep.py"), "ring or replay or one_step"),
    Mutation("count_not_capped", "core/memory.py", "return np.minimum(self.completed, self.ring_capacity)",
             "return self.completed", ("test_networks_memory.py",)),
    Mutation("window_runs_past_the_episode_end", "core/memory.py",
             "m = np.where(stop, ends.argmax(axis=-1) + 1, n)", "m = np.full(t.shape, n)",
             ("test_nstep.py",), "windows"),
    Mutation("bootstrap_from_the_next_episode", "core/memory.py",
             "bootstrap = np.where(stop[..., None], self.final_obs[k, self.end_slot[k, last]],",
             "bootstrap = np.where(False, self.final_obs[k, self.end_slot[k, last]],", ("test_nstep.py",), "windows"),
    Mutation("nstep_end_truncation_terminal", "core/memory.py",
             "done = np.where(stop, self.done[k, last], False)", "done = stop",
             ("test_nstep.py",), "windows"),
    Mutation("side_ring_overwrites_slots_in_use", "core/memory.py",
             "while np.any(t - self.final_step[agents, slot] < self.rows):", "while False:",
             ("test_nstep.py",), "side_ring"),
    # rng.py and envs.py: counter-based streams, the training seed range
    Mutation("streams_share_numbers", "core/rng.py", "x = _mix(s * _GOLDEN + np.uint64(stream))",
             "x = _mix(s * _GOLDEN)", ("test_rng.py",)),
    Mutation("block_refilled_from_the_wrong_counter", "core/rng.py", "self._fill(stale, low[stale])",
             "self._fill(stale, high[stale])", ("test_rng.py",), "block"),
    Mutation("train_seeds_past_the_limit", "core/envs.py", "rng.integers(rng.TRAIN_SEED_LIMIT, agent_seed",
             "rng.integers(rng.TRAIN_SEED_LIMIT + 64, agent_seed", ("test_rng.py",)),
    # trainer.py, train_state.py and rundir.py: the resume paths
    Mutation("resume_forgets_best_theta", "training/train_state.py", "best_theta.copy_(tensors[\"best_theta\"])",
             "pass", ("test_resume_cuts.py",), "ctrl_c"),
    Mutation("resume_keeps_csv_rows_past_the_checkpoint", "io/rundir.py", "handle.truncate(rewind_to)", "pass",
             ("test_resume_cuts.py",), "sigkill"),
    Mutation("keep_best_against_the_population", "training/scoring.py", "if mean > state.best_mean[k]:",
             "if mean > state.best_mean.max():", ("test_resume_cuts.py",), "keep_best"),
    Mutation("resume_ignores_how_the_checkpoint_stepped", "training/trainer.py",
             "if saved.get(\"compiled\", False) != self.compiled:", "if False:",
             ("test_runtime.py",), "resumes"),
    Mutation("resume_builds_without_the_toolchain_check", "training/compiling.py",
             "problem = compile_works(learner.device.type)", "problem = \"\"",
             ("test_runtime.py",), "resumes"),
    Mutation("resume_forgets_the_episode_in_flight", "core/envs.py",
             "self.start(int(k) * self.num_envs + e, int(episode), actions)",
             "self.start(int(k) * self.num_envs + e, int(episode))", ("test_resume_cuts.py",), "ctrl_c"),
    # the env axis (num_envs): rings per env, periods crossed by a tick of E steps, per-env ε
    Mutation("windows_cross_envs", "core/memory.py", "return agent * self.num_envs + env, idx - before[agent, env]",
             "return agent * self.num_envs + 0 * env, idx - before[agent, env]", ("test_envs_axis.py",)),
    Mutation("phases_by_divisibility", "training/budget.py",
             "phases = env_steps // self.train_every - before // self.train_every  # (K,)",
             "phases = (env_steps % self.train_every == 0).astype(np.int64)  # (K,)", ("test_envs_axis.py",),
             "learning_phases"),
    Mutation("phases_before_the_memory_holds_a_batch", "training/budget.py",
             "due &= (env_steps >= self.learning_starts) & (stored >= self.batch_size)",
             "due &= env_steps >= self.learning_starts", ("test_budget.py", "test_train.py")),
    Mutation("one_epsilon_for_all_envs", "training/trainer.py",
             "counters = self.state.env_steps[:, None] + np.arange(e)        # (K, E): the agent's step of each env",
             "counters = self.state.env_steps[:, None] + 0 * np.arange(e)    # (K, E): the agent's step of each env",
             ("test_envs_axis.py",), "explores"),
    Mutation("budget_overshoots_by_a_tick", "training/trainer.py", "envs = np.minimum(envs, steps_left)",
             "envs = envs", ("test_envs_axis.py",), "budget"),
    Mutation("clock_never_at_its_own_cost", "apps/tune/study.py",
             "return NEVER_SOLVED_FACTOR * float(seed[\"budget\"]) * CLOCK_NEVER_US / 1e6",
             "return NEVER_SOLVED_FACTOR * float(seed[\"budget\"]) * float(seed[\"us_per_step\"]) / 1e6",
             ("test_tune.py",), "clock"),
    # learner.py: the averaged evaluation weights (eval_average)
    Mutation("resume_forgets_the_averaged_weights", "core/learner.py",
             "for name in (*CHECKPOINTED, \"average\") if name in self.tensors}", "for name in CHECKPOINTED}",
             ("test_options.py",), "resumes"),
    Mutation("averaged_weights_not_updated", "core/learner.py", "average.copy_(torch.where(stepping.unsqueeze(1)",
             "(torch.where(stepping.unsqueeze(1)", ("test_options.py",), "average"),
    Mutation("write_not_atomic", "io/rundir.py", "with os.fdopen(fd, \"wb\") as handle:",
             "with open(path, \"wb\") as handle:",  # in place: a failed or killed write leaves half a file
             ("test_faults.py",), "midway or during_a_checkpoint_write"),
    # issue 30: the five named faults, then more of their kinds (a per-agent value taken from agent 0,
    # a stream read under another's name or counter, a guarantee where two values differ, a refusal
    # dropped, a loader that unpickles)
    Mutation("one_step_bootstrap_by_done", "core/memory.py", "bootstrap = np.where(ended[..., None], self.final_obs",
             "bootstrap = np.where(done[..., None], self.final_obs", ("test_guarantees.py",), "one_step"),
    Mutation("block_span_off_by_one", "core/rng.py", "if np.any(high - low >= self.length):",
             "if np.any(high - low > self.length):", ("test_streams.py",), "block"),
    Mutation("resume_forgets_the_100_episode_window", "training/train_state.py",
             "[deque(r, maxlen=MEAN_WINDOW) for r in data[f.name]]",
             "[deque(maxlen=MEAN_WINDOW) for r in data[f.name]]", ("test_per_agent.py",),
             "cut_before"),
    Mutation("job_dir_named_by_its_index", "jobs/job.py", "None if folder is None else str(folder / job_key(configs))",
             "None if folder is None else str(folder / f\"job-{index}\")", ("test_guarantees.py",),
             "job or grouping"),
    Mutation("linear_horizon_from_agent_0", "training/population.py",
             "else max(c.epsilon_fraction * c.budget[1], 1.0) for c in configs])",
             "else max(configs[0].epsilon_fraction * configs[0].budget[1], 1.0) for c in configs])",
             ("test_exploration.py",)),
    Mutation("one_step_done_is_ended", "core/memory.py", "reward, done = self.reward[k, row], self.done[k, row]",
             "reward, done = self.reward[k, row], ended", ("test_guarantees.py",), "one_step"),
    Mutation("eval_coin_is_the_explore_coin", "core/rng.py", "EVAL_COIN = 5", "EVAL_COIN = 1", ("test_streams.py",),
             "share"),
    Mutation("random_action_reads_the_coin_stream", "core/exploration.py",
             "self.random_action = rng.Block(seeds, rng.EXPLORE_ACTION,",
             "self.random_action = rng.Block(seeds, rng.EXPLORE_COIN,", ("test_streams.py",), "training_reads"),
    Mutation("exploration_coin_counted_by_episodes", "core/exploration.py",
             "explore = self.coin(counters.T).T < epsilon",
             "explore = self.coin(np.broadcast_to(episodes[:, None], counters.shape).T).T < epsilon",
             ("test_streams.py",), "training_reads"),
    Mutation("replay_counted_by_env_steps", "training/trainer.py",
             "sample = self.memory.sample(self.state.updates + np.arange(len(mask))[:, None], done)",
             "sample = self.memory.sample(self.state.env_steps + np.arange(len(mask))[:, None], done)",
             ("test_streams.py",), "training_reads"),
    Mutation("evaluation_explores_with_the_training_coin", "core/evaluate.py", "rng.uniform(seed, rng.EVAL_COIN, step)",
             "rng.uniform(seed, rng.EXPLORE_COIN, step)", ("test_streams.py",), "evaluation_exploration"),
    Mutation("epsilon_floor_from_agent_0", "training/population.py", "_column(configs, \"epsilon_min\")",
             "np.full(len(configs), configs[0].epsilon_min)", ("test_exploration.py",)),
    Mutation("per_step_never_floors", "core/exploration.py",
             "return np.maximum(low, start * decay ** steps)", "return start * decay ** steps",
             ("test_exploration.py",), "per_step"),
    Mutation("stop_rule_from_agent_0", "training/trainer.py", "mean100 >= self.population.stop_at[k]:",
             "mean100 >= self.population.stop_at[0]:",
             ("test_per_agent.py",), "budget_and_stop"),
    Mutation("episode_budget_from_agent_0", "training/trainer.py", "self.state.episodes[k] >= self.budget.limit[k]:",
             "self.state.episodes[k] >= self.budget.limit[0]:", ("test_per_agent.py",), "budget_and_stop"),
    Mutation("step_budget_from_agent_0", "training/trainer.py",
             "self.state.active &= self.state.env_steps < self.budget.limit",
             "self.state.active &= self.state.env_steps < self.budget.limit[0]", ("test_train.py",),
             "differ_in_numbers"),
    Mutation("learning_starts_from_agent_0", "training/budget.py", "(env_steps >= self.learning_starts)",
             "(env_steps >= self.learning_starts[0])", ("test_per_agent.py",), "itself_alone"),
    Mutation("nstep_discounts_from_agent_0", "training/population.py", "tuple(c.gamma for c in configs)",
             "(configs[0].gamma,) * len(configs)",
             ("test_per_agent.py",), "itself_alone"),
    Mutation("lr_schedule_over_agent_0s_budget", "training/budget.py",
             "env_steps) / self.limit", "env_steps) / self.limit[0]",
             ("test_per_agent.py",), "itself_alone"),
    Mutation("constant_rate_rounded_beside_a_schedule", "core/learner.py", "rates[k] == float(np.float32(lr))", "False",
             ("test_per_agent.py",), "itself_alone"),
    Mutation("tau_from_agent_0", "training/population.py", "target_tau=_column(configs, \"target_tau\")",
             "target_tau=np.full(len(configs), configs[0].target_tau)", ("test_train.py",), "differ_in_numbers"),
    Mutation("target_period_from_agent_0", "training/population.py",
             "target_update=_column(configs, \"target_update\", np.int64)",
             "target_update=np.full(len(configs), configs[0].target_update, dtype=np.int64)", ("test_train.py",),
             "differ_in_numbers"),
    Mutation("stale_job_dirs_kept", "jobs/job.py", "if entry.name not in wanted:", "if False:", ("test_guarantees.py",),
             "remove_stale"),
    Mutation("pickle_fallback_for_other_names", "io/checkpoint.py", "tensors = load_file(str(path))",
             "tensors = load_file(str(path)) if path.suffix == \".safetensors\" else "
             "torch.load(str(path), weights_only=False)", ("test_safe_loading.py",), "any_name"),
    Mutation("file_objects_unpickled", "io/checkpoint.py", "raise ModelFileError(f\"a {what} is read from a file name",
             "return torch.load(path, weights_only=False), {}\n        raise ModelFileError(f\"a {what} is read from",
             ("test_safe_loading.py",), "file_objects"),
    Mutation("population_of_mixed_budgets_accepted", "config/schema.py", "if first.budget[0] != other.budget[0]:",
             "if False:", ("test_refusals.py",), "population_mixed"),
    Mutation("evaluate_negative_seed_accepted", "cli/commands.py",
             "if args.seed < 0:", "if False:", ("test_refusals.py",),
             "evaluate_negative_seed"),
    Mutation("model_and_pretrained_both_accepted", "cli/commands.py", "if args.pretrained == (args.model is not None):",
             "if not args.pretrained and args.model is None:", ("test_refusals.py",), "model_and_pretrained"),
    Mutation("epsilon_min_above_start_accepted", "config/schema.py", "check(c.epsilon_min <= c.epsilon_start,",
             "check(True,", ("test_refusals.py",), "epsilon_above_start"),
    Mutation("episode_ended_by_termination_only", "training/trainer.py", "ended = terminated | truncated",
             "ended = terminated", ("test_guarantees.py",), "stores"),
    Mutation("trainer_ignores_the_truncation_mode", "training/trainer.py",
             "done_flags(terminated, truncated, self.population.truncation)",
             "done_flags(terminated, truncated, \"bootstrap\")", ("test_guarantees.py",), "stores"),
    Mutation("adam_groups_by_agent_0", "core/learner.py", "groups.setdefault(key, []).append(i)",
             "groups.setdefault((key[0], *next(iter(groups), key)[1:]), []).append(i)",
             ("test_per_agent.py",), "itself_alone"),
    Mutation("experiment_refuses_after_making_its_folder", "apps/experiments/runner.py",
             "plan(specs, None, seeds, overrides, population_size, 1, variant_seeds)  # its refusals",
             "pass  # its refusals",
             ("test_refusals.py",), "experiment_zero or experiment_seed_set"),
    Mutation("claim_leaves_the_folders_it_made", "io/rundir.py", "                    folder.rmdir()",
             "                    pass", ("test_rundir.py",), "claimed"),
    Mutation("split_keeps_the_source_agent_numbers", "jobs/split.py", "agent=entry[\"agent\"] - start",
             "agent=entry[\"agent\"]", ("test_parallel.py",), "split_and_merge"),
    Mutation("ray_said_to_share_the_disk", "jobs/backends.py", "    workers: int = 1\n    shares_disk: bool = False",
             "    workers: int = 1\n    shares_disk: bool = True", ("test_parallel.py",), "backend_carries"),
    Mutation("train_state_saves_one_field_less", "training/train_state.py", "for f in fields(self):",
             "for f in fields(self)[1:]:", ("test_resume_cuts.py",), "train_state"),
    Mutation("submit_keeps_finished_run_dirs", "jobs/backends.py",
             "            else:\n                discard(job)", "            else:\n                pass",
             ("test_parallel.py",), "submit"),
    Mutation("submit_keeps_stale_leftovers", "jobs/backends.py", "    remove_stale(folder, todo)\n    by_index",
             "    by_index", ("test_parallel.py",), "submit"),
    Mutation("run_logs_rewind_forgotten", "io/run_logs.py", "rundir.EPISODE_COLUMNS, episodes)",
             "rundir.EPISODE_COLUMNS)", ("test_resume_cuts.py",), "sigkill"),
    Mutation("final_test_of_the_last_weights_always", "training/scoring.py",
             "use_best = ((state.best_step >= 0) & spec.keep_best) | solved",
             "use_best = ((state.best_step >= 0) & False) | solved",
             ("test_resume_cuts.py",), "saved_weights or ctrl_c"),
    Mutation("what_changed_says_nothing_of_seeds", "apps/specfile.py", "if old.get(\"seeds\") != new.get(\"seeds\"):",
             "if False:", ("test_tune.py",), "rerun_continues"),
    # (needs Ray installed, as `make mutants` does: without it the test skips and the mutation survives)
    Mutation("tune_mean_aggregate_is_the_iqm", "apps/tune/spec.py",
             "return iqm(values) if aggregate == \"iqm\" else float(sum(values) / len(values))",
             "return iqm(values)", ("test_tune.py",), "aggregate"),
    Mutation("tune_tested_seeds_counts_every_seed", "apps/tune/study.py",
             "trial.set_user_attr(\"tested_seeds\", len(tests))",
             "trial.set_user_attr(\"tested_seeds\", len(result[\"seeds\"]))", ("test_tune.py",), "clock_to_solve"),
    Mutation("resume_memory_of_another_shape", "training/train_state.py",
             "\"memory_obs\": memory.obs.shape}", "}", ("test_faults.py",),
             "another_architecture"),
    Mutation("ray_task_not_retried", "jobs/backends.py", "max_retries=1", "max_retries=0", ("test_experiments_run.py",),
             "ray"),
    # statistics, the network's head and norms, time limits, the verdicts, the rate's schedules
    Mutation("iqm_is_the_mean", "core/stats.py", "lo, hi = 0.25 * n, 0.75 * n", "lo, hi = 0.0, float(n)",
             ("test_stats.py", "test_experiments.py")),
    Mutation("bootstrap_interval_one_sided", "core/stats.py", "alpha = (1 - confidence) / 2", "alpha = 1 - confidence",
             ("test_stats.py", "test_experiments.py")),
    Mutation("dueling_advantage_not_centred", "core/networks.py",
             "return value + (advantage - advantage.mean(dim=-1, keepdim=True))", "return value + advantage",
             ("test_networks_memory.py",)),
    Mutation("layer_norm_not_centred", "core/networks.py", "centred = z - mean", "centred = z + 0 * mean",
             ("test_networks_memory.py",)),
    Mutation("time_limit_one_step_late", "core/envs.py",
             "if self.limit is not None and self.length[slot] >= self.limit:",
             "if self.limit is not None and self.length[slot] > self.limit:",
             ("test_envs_axis.py", "test_test_lengths.py", "test_train.py")),
    Mutation("at_time_limit_counts_one_short", "core/evaluate.py", "(lengths >= time_limit).mean()",
             "(lengths >= time_limit - 1).mean()", ("test_test_lengths.py",), "share"),
    Mutation("test_seeds_are_the_evaluation_seeds", "core/evaluate.py", "base = rng.TEST_SEED_BASE + seed * 10_000_000",
             "base = rng.EVAL_SEED_BASE + seed * 10_000_000", ("test_rng.py", "test_train.py", "test_guarantees.py")),
    Mutation("solved_verdict_by_the_upper_end", "apps/experiments/verdicts.py",
             "if all(by[n].ci[0] >= SOLVED_AT for n in items):", "if all(by[n].ci[1] >= SOLVED_AT for n in items):",
             ("test_experiments.py",)),
    Mutation("winner_despite_overlap", "apps/experiments/verdicts.py",
             "overlapping = [v for v in rest if v.ci[1] >= top.ci[0]]", "overlapping = []", ("test_experiments.py",)),
    Mutation("claims_from_two_seeds", "apps/experiments/verdicts.py", "MIN_SEEDS_CLAIM = 3", "MIN_SEEDS_CLAIM = 2",
             ("test_experiments.py",)),
    Mutation("solve_episode_counted_from_0", "apps/experiments/verdicts.py",
             "solve_episode, solve_steps = float(hit[0] + 1), float(steps[hit[0]])",
             "solve_episode, solve_steps = float(hit[0]), float(steps[hit[0]])", ("test_experiments.py",)),
    Mutation("headline_counts_every_experiment", "apps/experiments/report.py",
             '            if item["entry"].get("spec", {}).get("paper")\n',
             '            if item["entry"].get("spec")\n',
             ("test_experiments.py",), "headline"),
    Mutation("findings_figure_misses_a_finding", "apps/experiments/report.py",
             "for number, (title, _, verdict) in enumerate(findings, start=1):",
             "for number, (title, _, verdict) in enumerate(findings[:-1], start=1):",
             ("test_experiments.py",), "figure_of_the_papers_findings"),
    Mutation("alike_ignores_the_test", "apps/experiments/verdicts.py",
             "and np.array_equal(a.episode_steps, b.episode_steps) and a.test_rewards == b.test_rewards)",
             "and np.array_equal(a.episode_steps, b.episode_steps))", ("test_experiments.py",), "alike"),
    Mutation("diverged_never_counts", "apps/experiments/verdicts.py",
             'return len(v.test) + v.diverged if kind == "never_solved" else len(v.test)', "return len(v.test)",
             ("test_experiments.py",), "diverged"),
    Mutation("diverged_counts_for_every_claim", "apps/experiments/verdicts.py",
             'return len(v.test) + v.diverged if kind == "never_solved" else len(v.test)',
             "return len(v.test) + v.diverged",
             ("test_experiments.py",), "diverged"),
    Mutation("checkpoints_follow_the_furthest_agent", "training/trainer.py",
             "self.state.checkpointed_at = self.state.episodes.copy()",
             "self.state.checkpointed_at = np.full_like(self.state.episodes, self.state.episodes.max())",
             ("test_resume_cuts.py",), "finished_first"),
    Mutation("merge_takes_the_first_shares_keys", "jobs/split.py",
             "for key in head if all(key in s for s in states)}", "for key in head}",
             ("test_resume_cuts.py",), "two_versions"),
    Mutation("old_share_not_filled", "jobs/split.py",
             "return {**saved, **TrainState.from_json(saved, k).to_json()}", "return saved",
             ("test_resume_cuts.py",), "two_versions"),
    Mutation("cosine_rate_a_quarter_wave", "core/learner.py",
             "return floor + (1.0 - floor) * 0.5 * (1.0 + np.cos(math.pi * f))",
             "return floor + (1.0 - floor) * 0.5 * (1.0 + np.cos(0.5 * math.pi * f))",
             ("test_per_agent.py", "test_config.py")),
    Mutation("linear_rate_without_its_floor", "core/learner.py", "return 1.0 - (1.0 - floor) * f", "return 1.0 - f",
             ("test_per_agent.py", "test_config.py")),
    Mutation("target_never_synced", "core/learner.py",
             "        if not mask.any():\n            return\n        with torch.no_grad():",
             "        if True:\n            return\n        with torch.no_grad():",
             ("test_learner.py", "test_per_agent.py")),
    # config ranges, the ε schedules, the sum tree and the importance weights
    Mutation("gamma_above_one_accepted", "config/schema.py", '"discount factor γ", interval("[0, 1]")',
             '"discount factor γ", interval("[0, inf)")', ("test_config.py", "test_refusals.py")),
    Mutation("batch_over_learning_starts_accepted", "config/schema.py", "check(c.batch_size <= c.learning_starts,",
             "check(True,", ("test_config.py", "test_refusals.py")),
    Mutation("num_envs_unbounded", "config/schema.py", "Range(lambda v: 1 <= v <= 256,", "Range(lambda v: 1 <= v,",
             ("test_config.py", "test_refusals.py", "test_envs_axis.py")),
    Mutation("eval_average_of_one_accepted", "config/schema.py", 'interval("[0, 1)", "in [0, 1): 0',
             'interval("[0, 1]", "in [0, 1): 0', ("test_config.py", "test_refusals.py", "test_per_agent.py")),
    Mutation("target_tau_zero_accepted", "config/schema.py", 'Polyak averaging at each sync", interval("(0, 1]")',
             'Polyak averaging at each sync", interval("[0, 1]")', ("test_config.py", "test_refusals.py")),
    Mutation("half_open_interval_closed", "config/checks.py", '(v < high if ends[-1] == ")" else v <= high)',
             "v <= high", ("test_properties.py",), "outside"),
    Mutation("per_episode_decay_without_its_floor", "core/exploration.py",
             "return np.maximum(low, start * decay ** episodes)", "return start * decay ** episodes",
             ("test_exploration.py",)),
    Mutation("linear_epsilon_overshoots", "core/exploration.py",
             "return start + (low - start) * np.minimum(progress, 1.0)",
             "return start + (low - start) * progress", ("test_exploration.py",)),
    Mutation("sum_tree_find_goes_left_on_ties", "core/prioritized.py", "right = v >= left", "right = v > left",
             ("test_prioritized.py",)),
    Mutation("sum_tree_scalar_set_skips_the_root", "core/prioritized.py", "                while node > 1:",
             "                while node > 2:", ("test_prioritized.py",)),
    Mutation("importance_weights_not_normalised", "core/prioritized.py",
             "weights = weights / weights.max(axis=-1, keepdims=True)", "weights = weights", ("test_prioritized.py",)),
    Mutation("priorities_without_eps", "core/prioritized.py", "priority = np.abs(td_errors[take]) + self.eps",
             "priority = np.abs(td_errors[take])", ("test_prioritized.py",)),
    Mutation("stratified_draws_all_in_the_first_part", "core/prioritized.py",
             "leaf = self.sums.find((np.arange(b) + u) / b * total)", "leaf = self.sums.find(u / b * total)",
             ("test_prioritized.py",)),
    # evaluations and the final test: who is evaluated and tested, with which weights and ε; losses; Adam compiled
    Mutation("stopped_agents_tested", "training/scoring.py", "ok = ~self.learner.diverged & ~state.stopped",
             "ok = ~self.learner.diverged", ("test_tune.py", "test_train.py")),
    Mutation("best_weights_are_the_online_ones", "training/scoring.py",
             "int(state.env_steps[k])\n                self.best_theta[k] = self.learner.evaluated[k].detach()",
             "int(state.env_steps[k])\n                self.best_theta[k] = self.learner.theta[k].detach()",
             ("test_train.py",), "averaged_evaluation"),
    Mutation("keep_best_off_ignored", "training/scoring.py",
             "use_best = ((state.best_step >= 0) & spec.keep_best) | solved",
             "use_best = (state.best_step >= 0) | solved", ("test_train.py", "test_resume_cuts.py")),
    Mutation("test_explores_at_epsilon_min", "training/population.py",
             "eval_epsilon=first.eval_epsilon", "eval_epsilon=first.epsilon_min",
             ("test_train.py", "test_guarantees.py")),
    Mutation("huber_loss_value_off_by_half", "core/learner.py", "0.5 * error.square(), absolute - 0.5)",
             "0.5 * error.square(), absolute - 1.0)", ("test_learner.py",)),
    Mutation("compiled_adam_without_bias_correction", "core/learner.py",
             "new_theta = theta - hyper[\"lr\"] / (1.0 - power1) * new_m / denom",
             "new_theta = theta - hyper[\"lr\"] * new_m / denom", ("test_runtime.py", "test_learner.py")),
    # episode seeds, population shapes and shares, overrides
    Mutation("train_seeds_ignore_the_agent", "core/envs.py",
             "return int(rng.integers(rng.TRAIN_SEED_LIMIT, agent_seed, rng.EPISODE_SEED, episode)[()])",
             "return int(rng.integers(rng.TRAIN_SEED_LIMIT, 0, rng.EPISODE_SEED, episode)[()])",
             ("test_streams.py", "test_rng.py", "test_envs_axis.py")),
    Mutation("shares_of_uneven_sizes", "jobs/job.py", "stop = start + size + (1 if i < extra else 0)",
             "stop = start + size + (extra if i == 0 else 0)", ("test_parallel.py",), "agents_to_workers"),
    Mutation("shape_key_ignores_the_budget_kind", "jobs/job.py", "    shared[\"budget\"] = config.budget[0]\n", "",
             ("test_parallel.py",), "budget_kind"),
    Mutation("random_actions_one_short", "core/rng.py",
             "return (raw % np.asarray(high, dtype=np.uint64)).astype(np.int64)",
             "return (raw % (np.asarray(high, dtype=np.uint64) - np.uint64(1))).astype(np.int64)",
             ("test_rng.py", "test_exploration.py", "test_streams.py")),
)


def run(mutation: Mutation, work: Path, timeout: float) -> tuple[str, float]:
    """Apply ``mutation`` in the copy ``work``, run its tests, restore; (verdict, seconds)."""
    path = work / "src" / "lunar_dqn" / mutation.file
    original = path.read_text()
    if original.count(mutation.old) != 1:
        return f"STALE (its text occurs {original.count(mutation.old)} times in {mutation.file})", 0.0
    path.write_text(original.replace(mutation.old, mutation.new))
    began = time.monotonic()
    try:
        cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
               *[str(work / "tests" / t) for t in mutation.tests]]
        if mutation.select:
            cmd += ["-k", mutation.select]
        env = {**os.environ, "PYTHONPATH": str(work / "src"), "OMP_NUM_THREADS": "1"}
        try:
            done = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=timeout)
            verdict = "SURVIVED" if done.returncode == 0 else (
                "KILLED" if done.returncode == 1 else f"ERROR (pytest exit {done.returncode})")
        except subprocess.TimeoutExpired:
            verdict = "KILLED (timeout)"
    finally:
        path.write_text(original)
    return verdict, time.monotonic() - began


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", help="mutations to run (names or prefixes; default: all)")
    parser.add_argument("--list", action="store_true", help="list the mutations and exit")
    parser.add_argument("--timeout", type=float, default=900, help="seconds per mutation (default 900)")
    args = parser.parse_args()
    chosen = [m for m in MUTATIONS if not args.names or any(m.name.startswith(n) for n in args.names)]
    if args.list:
        for m in MUTATIONS:
            print(f"{m.name:44s} {m.file:14s} {' '.join(m.tests)}" + (f" -k {m.select}" if m.select else ""))
        return 0
    if not chosen:
        print(f"mutants: no mutation named {' '.join(args.names)} (see --list)", file=sys.stderr)
        return 2
    survivors = []
    with tempfile.TemporaryDirectory(prefix="lunar-dqn-mutants-") as tmp:
        work = Path(tmp)
        for part in ("src", "tests", "tools", "pyproject.toml"):
            copy = shutil.copytree if (ROOT / part).is_dir() else shutil.copy2
            copy(ROOT / part, work / part)
        for m in chosen:
            verdict, seconds = run(m, work, args.timeout)
            print(f"{verdict:10s} {m.name:44s} ({seconds:.0f} s: {' '.join(m.tests)})", flush=True)
            if not verdict.startswith("KILLED"):
                survivors.append(f"{m.name}: {verdict}")
    print(f"{len(chosen) - len(survivors)} of {len(chosen)} mutations killed"
          + (f"; not killed: {', '.join(survivors)}" if survivors else ""))
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
