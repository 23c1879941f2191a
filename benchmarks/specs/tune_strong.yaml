# The search for `strong` (issue 20): the options against the evaluation-to-evaluation swings
# (Polyak-averaged evaluation weights, a learning-rate schedule, LayerNorm, a dueling head) with the
# learning rate, batch size, target period, n-step, memory size and budget. Objective: the mean of
# the last greedy 100-episode evaluation (evaluation seeds, never the test's), the IQM over 3 seeds
# per trial (400-402: this study's own; the confirmation uses 500-504). Budgets of 100k-200k env
# steps, not strong's 400k: a 400k trial of 3 agents takes about an hour on this machine, and a
# strong training within 10 minutes on one core is the issue's other goal. Pruning: the median rule
# on the evaluations after 50k steps.
#   lunar-dqn tune run benchmarks/specs/tune_strong.yaml --out runs/tune-strong --population-size 1 --workers 2
#   lunar-dqn tune report runs/tune-strong
name: tune_strong
preset: strong
overrides: {seed: 400, eval_every: 25000, eval_episodes: 100, test_trials: 1, test_episodes: 100}
space:
  env_steps: {choice: [100000, 150000, 200000]}
  learning_rate: {log_uniform: [2.0e-4, 2.0e-3]}
  learning_rate_schedule: {choice: [constant, linear, cosine]}
  eval_average: {choice: [0.0, 0.001, 0.005, 0.02]}
  layer_norm: {choice: [false, true]}
  dueling: {choice: [false, true]}
  batch_size: {choice: [64, 128]}
  target_update: {int: [250, 2000], step: 250}
  n_step: {choice: [1, 3, 5]}
  memory_size: {choice: [50000, 100000, 200000]}
objective: final_eval
seeds: 3
trials: 16
sampler: {name: tpe, seed: 0, n_startup_trials: 6}
pruner: {name: median, n_startup_trials: 3, n_warmup_steps: 50000}
enqueue: [{env_steps: 200000, learning_rate: 5.0e-4, learning_rate_schedule: constant, eval_average: 0.0,
           layer_norm: false, dueling: false, batch_size: 64, target_update: 500, n_step: 3, memory_size: 200000}]
