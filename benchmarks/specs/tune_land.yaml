# The first training lands (issue 44): which fast-regime config lands on every seed once training
# stops when it has landed. Every trial stops an agent at the first 30-episode greedy evaluation
# >= 200 that a 100-episode confirmation on other fresh seeds agrees with (stop_when_solved), keeps
# ε falling over 16k env steps whatever the cap (epsilon_steps, fast's 0.161 x 100k), and caps the
# run at 200k env steps. Scored by the mean env steps to the confirmed solve over 20 tuning seeds
# (400-419, none used by an earlier study; a miss counts 2 x the cap, so each weighs 1/20), then
# its tested weights' 100-episode test (test_iqm). The four trials are enqueued: fast_avg2 (fast +
# eval_average 0.002, tune_steady's 12/12), its 0.005 neighbour, 4 gradient steps a phase (replay
# ratio 32), and a slower learner (lr 2e-3, target 2,000); trained as one population.
#   lunar-dqn tune run benchmarks/specs/tune_land.yaml --out runs/tune-land --population-size 4 --workers 1
#   lunar-dqn tune report runs/tune-land
name: tune_land
preset: fast
overrides: {seed: 400, env_steps: 200000, eval_every: 10000, eval_episodes: 30, stop_when_solved: true,
            confirm_episodes: 100, epsilon_steps: 16000, test_trials: 1, test_episodes: 100}
space:
  eval_average: {choice: [0.002, 0.005]}
  learning_rate: {log_uniform: [1.5e-3, 4.0e-3]}
  target_update: {int: [750, 2000], step: 250}
  gradient_steps: {int: [3, 4]}
objective: steps_to_solve
aggregate: mean
seeds: 20
trials: 4
sampler: {name: tpe, seed: 0, n_startup_trials: 4}
pruner: none
enqueue:
  - {eval_average: 0.002, learning_rate: 2.8338929711715878e-3, target_update: 1250, gradient_steps: 3}
  - {eval_average: 0.005, learning_rate: 2.8338929711715878e-3, target_update: 1250, gradient_steps: 3}
  - {eval_average: 0.002, learning_rate: 2.8338929711715878e-3, target_update: 1250, gradient_steps: 4}
  - {eval_average: 0.002, learning_rate: 2.0e-3, target_update: 2000, gradient_steps: 3}
