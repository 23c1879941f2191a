study: tune_land
storage: null
seeds: 20
set: {}
spec:
  name: tune_land
  preset: fast
  overrides:
    seed: 400
    env_steps: 200000
    eval_every: 10000
    eval_episodes: 30
    stop_when_solved: true
    confirm_episodes: 100
    epsilon_steps: 16000
    test_trials: 1
    test_episodes: 100
  space:
    eval_average:
      choice:
      - 0.002
      - 0.005
    learning_rate:
      log_uniform:
      - 0.0015
      - 0.004
    target_update:
      int:
      - 750
      - 2000
      step: 250
    gradient_steps:
      int:
      - 3
      - 4
  objective: steps_to_solve
  aggregate: mean
  seeds: 20
  trials: 4
  sampler:
    name: tpe
    seed: 0
    n_startup_trials: 4
  pruner: none
  enqueue:
  - eval_average: 0.002
    learning_rate: 0.0028338929711715878
    target_update: 1250
    gradient_steps: 3
  - eval_average: 0.005
    learning_rate: 0.0028338929711715878
    target_update: 1250
    gradient_steps: 3
  - eval_average: 0.002
    learning_rate: 0.0028338929711715878
    target_update: 1250
    gradient_steps: 4
  - eval_average: 0.002
    learning_rate: 0.002
    target_update: 2000
    gradient_steps: 3
