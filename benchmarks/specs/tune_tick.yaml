# The retune of the default for the clock once the tick is cheap (issue 18, item 6): env steps to
# the first greedy evaluation >= 200, over the network size, batch size, gradient steps per env
# step (train_every stays 4: gradient_steps / 4 of them), learning rate, target period and n-step
# returns, 5 tuning seeds per trial (300-304: this study's own; the time-to-solve benchmark uses
# 1000+, no test seed takes part). The trial's seconds follow from its env steps and the measured
# µs per env step of its shape (benchmarks/tick_cost.py), so the study is not timed on a busy clock.
#   lunar-dqn tune run benchmarks/specs/tune_tick.yaml --out runs/tune-tick --population-size 1 --workers 2
#   lunar-dqn tune report runs/tune-tick
name: tune_tick
preset: default
overrides: {seed: 300, env_steps: 100000, eval_every: 10000, eval_episodes: 50, test_trials: 1, test_episodes: 100}
space:
  hidden_sizes: {choice: [[64, 64], [128, 64], [128, 128], [256, 128]]}
  batch_size: {choice: [32, 64, 128]}
  gradient_steps: {int: [1, 4]}
  learning_rate: {log_uniform: [3.0e-4, 3.0e-3]}
  target_update: {int: [250, 2000], step: 250}
  n_step: {choice: [1, 3, 5]}
objective: steps_to_solve
seeds: 5
trials: 14
sampler: {name: tpe, seed: 0, n_startup_trials: 6}
pruner: none                     # a pruner compares evaluation means: final_eval only
enqueue: [{hidden_sizes: [256, 128], batch_size: 64, gradient_steps: 4, learning_rate: 1.0e-3, target_update: 500, n_step: 3}]
