# The regime, scanned (issue 27): at 16 envs per agent, what the replay ratio buys in seconds.
# Not a search: five configs enqueued and nothing sampled, each on the 3 tuning seeds 300-302 of
# tune_envs (never the held-out 1000+), a 100k budget and a 30-episode greedy evaluation every 5k;
# objective clock_to_solve (env steps to the first evaluation >= 200 x the config's measured µs per
# env step alone). The default first, then E 16 at replay ratios 64, 32 and 16, and E 8 at 32.
#   lunar-dqn tune run benchmarks/specs/tune_regime.yaml --out runs/tune-regime --population-size 3 --workers 1
#   lunar-dqn tune report runs/tune-regime
name: tune_regime
preset: default
overrides: {seed: 300, env_steps: 100000, eval_every: 5000, eval_episodes: 30, test_trials: 1, test_episodes: 50}
space:
  num_envs: {choice: [1, 8, 16]}
  train_every: {choice: [4, 8, 16]}
  gradient_steps: {choice: [1, 2, 4]}
  batch_size: {choice: [64, 256]}
objective: clock_to_solve
seeds: 3
trials: 5
sampler: {name: random, seed: 0}
pruner: none
enqueue:
  - {num_envs: 1, train_every: 4, gradient_steps: 4, batch_size: 64}
  - {num_envs: 16, train_every: 16, gradient_steps: 4, batch_size: 256}
  - {num_envs: 16, train_every: 16, gradient_steps: 2, batch_size: 256}
  - {num_envs: 16, train_every: 16, gradient_steps: 1, batch_size: 256}
  - {num_envs: 8, train_every: 8, gradient_steps: 1, batch_size: 256}
