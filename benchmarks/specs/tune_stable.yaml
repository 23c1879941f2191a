# The clock search, third round (issue 27): `fast` solves 7 of 8 tuning seeds within 100k env steps
# but its greedy evaluations swing between about 100 and 230 from one 10k to the next (a 200k
# diagnostic of fast on seeds 310-317: docs/tuning.md, "Stable"), so a seed solves only when a swing
# happens to cross 200 at an evaluation. This study keeps fast's regime (8 envs, 3 x 64 every 8,
# 64/64, LayerNorm, dueling, n-step 2) and searches what steadies a policy late in training: a
# decaying learning rate (linear or cosine, to a floor), an averaged copy of the weights for the
# evaluations (eval_average), less exploration at the end (epsilon_min), the target period and the
# rate itself. Scored as tune_every_seed: the mean clock_to_solve over 8 tuning seeds (310-317), so
# a missed seed costs 125 s; a 100k budget with a 30-episode evaluation every 10k; no clock limit.
# Enqueued first: fast itself (its baseline in this run), fast with a cosine rate, fast with
# averaged evaluation weights.
#   lunar-dqn tune run benchmarks/specs/tune_stable.yaml --out runs/tune-stable --population-size 1 --workers 1
#   lunar-dqn tune report runs/tune-stable
name: tune_stable
preset: fast
overrides: {seed: 310, env_steps: 100000, eval_every: 10000, eval_episodes: 30, test_trials: 1, test_episodes: 50}
space:
  learning_rate_schedule: {choice: [constant, linear, cosine]}
  learning_rate_floor: {uniform: [0.05, 0.5]}
  eval_average: {choice: [0.0, 0.002, 0.005, 0.01]}
  epsilon_min: {choice: [0.01, 0.05, 0.1]}
  learning_rate: {log_uniform: [1.5e-3, 4.0e-3]}
  target_update: {int: [750, 2000], step: 250}
objective: clock_to_solve
aggregate: mean
seeds: 8
trials: 10
sampler: {name: tpe, seed: 0, n_startup_trials: 3}
pruner: none
enqueue:
  - {learning_rate_schedule: constant, learning_rate_floor: 0.1, eval_average: 0.0, epsilon_min: 0.1,
     learning_rate: 2.8338929711715878e-3, target_update: 1250}
  - {learning_rate_schedule: cosine, learning_rate_floor: 0.1, eval_average: 0.0, epsilon_min: 0.1,
     learning_rate: 2.8338929711715878e-3, target_update: 1250}
  - {learning_rate_schedule: constant, learning_rate_floor: 0.1, eval_average: 0.005, epsilon_min: 0.1,
     learning_rate: 2.8338929711715878e-3, target_update: 1250}
