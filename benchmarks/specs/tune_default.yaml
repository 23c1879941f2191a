# The Optuna study that feeds the default's retune for time to solve (issue 11, "use it" 1):
# env steps to the first greedy evaluation >= 200, over the numbers a population may vary (so each
# batch of asked trials trains as one population), the current default enqueued first. Seeds
# 200+ are this study's own: the time-to-solve benchmark uses 1000+, no test seed takes part.
#   lunar-dqn tune run benchmarks/specs/tune_default.yaml --out runs/tune-default --population-size 8 --workers 2
#   lunar-dqn tune report runs/tune-default
name: tune_default
preset: default
overrides: {seed: 200, env_steps: 100000, eval_every: 10000, eval_episodes: 50, test_trials: 1, test_episodes: 100}
space:
  learning_rate: {log_uniform: [2.0e-4, 2.0e-3]}
  target_update: {int: [100, 2000], step: 100}
  epsilon_fraction: {uniform: [0.05, 0.3]}
  gamma: {uniform: [0.98, 0.995]}
objective: steps_to_solve
seeds: 1
trials: 16
sampler: {name: tpe, seed: 0, n_startup_trials: 8}
pruner: none
enqueue: [{learning_rate: 1.0e-3, target_update: 500, epsilon_fraction: 0.15, gamma: 0.99}]
