# The default searched for the clock once envs are an axis (issue 27, item 5): one agent's seconds
# to the first greedy evaluation >= 200 (clock_to_solve: env steps to solve x the trial's measured
# µs per env step alone, lunar_dqn.apps.tune.clock), over E (num_envs), the replay ratio (train_every,
# gradient_steps, batch_size), learning rate, n-step, LayerNorm, dueling, target period, network
# size and the ε fraction, on a 100k budget (the regime scan's: a config cheap enough per env step
# may still solve in 30 s at 100k), a seed stopped once its clock passes 60 s, twice the goal
# (clock_limit_s: such a seed counts as never solved, and the study costs hours less). 5 tuning
# seeds per trial (300-304: tuning seeds of tune_tick; the time-to-solve benchmark's held-out seeds
# are 1000+), trained as one population per trial; the default enqueued first, then a guess in the
# many-env regime.
#   lunar-dqn tune run benchmarks/specs/tune_envs.yaml --out runs/tune-envs --population-size 5 --workers 1
#   lunar-dqn tune report runs/tune-envs
name: tune_envs
preset: default
overrides: {seed: 300, env_steps: 100000, eval_every: 5000, eval_episodes: 30, test_trials: 1, test_episodes: 50}
space:
  num_envs: {choice: [1, 4, 8, 16, 32]}
  train_every: {choice: [4, 8, 16, 32]}    # with gradient_steps and batch_size: a replay ratio of 2-256
  gradient_steps: {int: [1, 4]}             # (the default's 64; above 256 no config can train 100k env
  batch_size: {choice: [64, 128, 256]}      # steps in 30 s here, and one such trial took an hour)
  learning_rate: {log_uniform: [3.0e-4, 3.0e-3]}
  n_step: {int: [1, 5]}
  layer_norm: {choice: [false, true]}
  dueling: {choice: [false, true]}
  target_update: {int: [250, 2000], step: 250}
  hidden_sizes: {choice: [[64, 64], [128, 128], [256, 128], [256, 256]]}
  epsilon_fraction: {uniform: [0.05, 0.3]}
objective: clock_to_solve
clock_limit_s: 60
seeds: 5
trials: 30
sampler: {name: tpe, seed: 0, n_startup_trials: 10}
pruner: none                     # a pruner compares evaluation means: final_eval only
enqueue:
  - {num_envs: 1, train_every: 4, gradient_steps: 4, batch_size: 64, learning_rate: 1.0e-3, n_step: 3,
     layer_norm: false, dueling: false, target_update: 500, hidden_sizes: [256, 128], epsilon_fraction: 0.15}
  - {num_envs: 16, train_every: 16, gradient_steps: 4, batch_size: 256, learning_rate: 1.0e-3, n_step: 3,
     layer_norm: false, dueling: false, target_update: 500, hidden_sizes: [256, 128], epsilon_fraction: 0.15}
