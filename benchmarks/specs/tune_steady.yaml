# The clock search, fourth round (issue 27): tune_stable found two configs that solved all 8 of its
# tuning seeds (310-317), both with an averaged copy of the weights for evaluation (eval_average):
# its trial 2 (fast + eval_average 0.005) and trial 7 (eval_average 0.002, epsilon_min 0.01,
# lr 3.4e-3, target 1500). On the held-out seeds 1000-1004 trial 2 solved 4 of 5, so 8 seeds
# cannot tell them apart from a config that misses one seed in five. This round scores a handful
# of neighbours of those two on 12 new tuning seeds (320-331), by the mean env steps to the first
# 30-episode greedy evaluation >= 200 (a missed seed counts as 2 x the budget, so each miss weighs
# 1/12 of the value): every trial keeps fast's regime, so env steps rank them as the clock would,
# and the trials train together as one population (bit-identical to training alone).
# Enqueued: fast (the baseline), tune_stable's trial 2 and trial 7, trial 2 with epsilon_min 0.01,
# trial 2 with eval_average 0.002, trial 2 with 4 gradient steps per learner phase.
#   lunar-dqn tune run benchmarks/specs/tune_steady.yaml --out runs/tune-steady --population-size 6 --workers 1
#   lunar-dqn tune report runs/tune-steady
name: tune_steady
preset: fast
overrides: {seed: 320, env_steps: 100000, eval_every: 10000, eval_episodes: 30, test_trials: 1, test_episodes: 50}
space:
  eval_average: {choice: [0.0, 0.002, 0.005]}
  epsilon_min: {choice: [0.01, 0.1]}
  learning_rate: {log_uniform: [1.5e-3, 4.0e-3]}
  target_update: {int: [750, 2000], step: 250}
  gradient_steps: {int: [3, 4]}
objective: steps_to_solve
aggregate: mean
seeds: 12
trials: 6
sampler: {name: tpe, seed: 0, n_startup_trials: 6}
pruner: none
enqueue:
  - {eval_average: 0.0, epsilon_min: 0.1, learning_rate: 2.8338929711715878e-3, target_update: 1250, gradient_steps: 3}
  - {eval_average: 0.005, epsilon_min: 0.1, learning_rate: 2.8338929711715878e-3, target_update: 1250, gradient_steps: 3}
  - {eval_average: 0.002, epsilon_min: 0.01, learning_rate: 3.403206846462567e-3, target_update: 1500, gradient_steps: 3}
  - {eval_average: 0.005, epsilon_min: 0.01, learning_rate: 2.8338929711715878e-3, target_update: 1250, gradient_steps: 3}
  - {eval_average: 0.002, epsilon_min: 0.1, learning_rate: 2.8338929711715878e-3, target_update: 1250, gradient_steps: 3}
  - {eval_average: 0.005, epsilon_min: 0.1, learning_rate: 2.8338929711715878e-3, target_update: 1250, gradient_steps: 4}
