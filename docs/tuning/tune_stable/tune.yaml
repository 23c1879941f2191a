study: tune_stable
storage: null
seeds: 8
set: {}
spec:
  name: tune_stable
  preset: fast
  overrides:
    seed: 310
    env_steps: 100000
    eval_every: 10000
    eval_episodes: 30
    test_trials: 1
    test_episodes: 50
  space:
    learning_rate_schedule:
      choice:
      - constant
      - linear
      - cosine
    learning_rate_floor:
      uniform:
      - 0.05
      - 0.5
    eval_average:
      choice:
      - 0.0
      - 0.002
      - 0.005
      - 0.01
    epsilon_min:
      choice:
      - 0.01
      - 0.05
      - 0.1
    learning_rate:
      log_uniform:
      - 0.0015
      - 0.004
    target_update:
      int:
      - 750
      - 2000
      step: 250
  objective: clock_to_solve
  aggregate: mean
  seeds: 8
  trials: 10
  sampler:
    name: tpe
    seed: 0
    n_startup_trials: 3
  pruner: none
  enqueue:
  - learning_rate_schedule: constant
    learning_rate_floor: 0.1
    eval_average: 0.0
    epsilon_min: 0.1
    learning_rate: 0.0028338929711715878
    target_update: 1250
  - learning_rate_schedule: cosine
    learning_rate_floor: 0.1
    eval_average: 0.0
    epsilon_min: 0.1
    learning_rate: 0.0028338929711715878
    target_update: 1250
  - learning_rate_schedule: constant
    learning_rate_floor: 0.1
    eval_average: 0.005
    epsilon_min: 0.1
    learning_rate: 0.0028338929711715878
    target_update: 1250
