# The clock search again, for a config that solves every seed (issue 27, item 5): tune_envs found
# the regime (8 envs, a replay ratio of 24-32, 64/64, 2-step returns) but scored a trial by the IQM
# over 5 seeds, which ignores one seed that never solves: its best (trial 18, the preset `fast`)
# missed 1 of 5 tuning seeds and 1 of 5 held-out seeds. Here a trial's value is the MEAN of its
# seeds' clock_to_solve over 8 new tuning seeds (310-317; the held-out seeds are 1000+), so each
# missed seed adds 1000 s / 8 = 125 s, more than any solve costs; the space is narrowed to that
# regime (4-16 envs, 64/64 or 128/128, n-step 2-3). Evaluations every 10k env steps (as the
# held-out benchmark's), not 5k: at 5k, 30-episode evaluations of 8 seeds took half of a trial's
# wall time; 10k is still ~2-3 s of clock. No clock_limit_s: a first run with a 45 s limit cut
# seeds at 43k-70k env steps where the calibration, taken beside a loaded sibling core, came out
# 2-3x its quiet value (a solve/no-solve must not hang on that noise), so every seed trains its
# whole budget unless it solves. Enqueued first: `fast` (tune_envs' trial 18), and the two
# configs of the limited run that solved seeds in the fewest env steps (its trials 9 and 6).
#   lunar-dqn tune run benchmarks/specs/tune_every_seed.yaml --out runs/tune-every-seed --population-size 1 --workers 1  (55 min here; docs/tuning.md)
#   lunar-dqn tune report runs/tune-every-seed
name: tune_every_seed
preset: default
overrides: {seed: 310, env_steps: 100000, eval_every: 10000, eval_episodes: 30, test_trials: 1, test_episodes: 50}
space:
  num_envs: {choice: [4, 8, 16]}
  train_every: {choice: [4, 8, 16]}
  gradient_steps: {int: [2, 6]}
  batch_size: {choice: [64, 128]}
  learning_rate: {log_uniform: [1.0e-3, 4.0e-3]}
  n_step: {int: [2, 3]}
  layer_norm: {choice: [false, true]}
  dueling: {choice: [false, true]}
  target_update: {int: [500, 2000], step: 250}
  hidden_sizes: {choice: [[64, 64], [128, 128]]}
  epsilon_fraction: {uniform: [0.08, 0.25]}
objective: clock_to_solve
aggregate: mean
seeds: 8
trials: 10
sampler: {name: tpe, seed: 0, n_startup_trials: 3}
pruner: none
enqueue:
  - {num_envs: 8, train_every: 8, gradient_steps: 3, batch_size: 64, learning_rate: 2.8338929711715878e-3, n_step: 2,
     layer_norm: true, dueling: true, target_update: 1250, hidden_sizes: [64, 64], epsilon_fraction: 0.16122554440795056}
  - {num_envs: 8, train_every: 8, gradient_steps: 5, batch_size: 64, learning_rate: 2.3316122773066723e-3, n_step: 3,
     layer_norm: false, dueling: true, target_update: 750, hidden_sizes: [64, 64], epsilon_fraction: 0.1264287972197424}
  - {num_envs: 8, train_every: 8, gradient_steps: 5, batch_size: 64, learning_rate: 3.7641816975886567e-3, n_step: 2,
     layer_norm: true, dueling: true, target_update: 2000, hidden_sizes: [64, 64], epsilon_fraction: 0.23398861289981876}
