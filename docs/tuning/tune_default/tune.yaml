study: tune_default
storage: null
seeds: 1
set: {}
spec:
  name: tune_default
  preset: default
  overrides:
    seed: 200
    env_steps: 100000
    eval_every: 10000
    eval_episodes: 50
    test_trials: 1
    test_episodes: 100
  space:
    learning_rate:
      log_uniform:
      - 0.0002
      - 0.002
    target_update:
      int:
      - 100
      - 2000
      step: 100
    epsilon_fraction:
      uniform:
      - 0.05
      - 0.3
    gamma:
      uniform:
      - 0.98
      - 0.995
  objective: steps_to_solve
  seeds: 1
  trials: 16
  sampler:
    name: tpe
    seed: 0
    n_startup_trials: 8
  pruner: none
  enqueue:
  - learning_rate: 0.001
    target_update: 500
    epsilon_fraction: 0.15
    gamma: 0.99
