study: tune_steady
storage: null
seeds: 12
set: {}
spec:
  name: tune_steady
  preset: fast
  overrides:
    seed: 320
    env_steps: 100000
    eval_every: 10000
    eval_episodes: 30
    test_trials: 1
    test_episodes: 50
  space:
    eval_average:
      choice:
      - 0.0
      - 0.002
      - 0.005
    epsilon_min:
      choice:
      - 0.01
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
    gradient_steps:
      int:
      - 3
      - 4
  objective: steps_to_solve
  aggregate: mean
  seeds: 12
  trials: 6
  sampler:
    name: tpe
    seed: 0
    n_startup_trials: 6
  pruner: none
  enqueue:
  - eval_average: 0.0
    epsilon_min: 0.1
    learning_rate: 0.0028338929711715878
    target_update: 1250
    gradient_steps: 3
  - eval_average: 0.005
    epsilon_min: 0.1
    learning_rate: 0.0028338929711715878
    target_update: 1250
    gradient_steps: 3
  - eval_average: 0.002
    epsilon_min: 0.01
    learning_rate: 0.003403206846462567
    target_update: 1500
    gradient_steps: 3
  - eval_average: 0.005
    epsilon_min: 0.01
    learning_rate: 0.0028338929711715878
    target_update: 1250
    gradient_steps: 3
  - eval_average: 0.002
    epsilon_min: 0.1
    learning_rate: 0.0028338929711715878
    target_update: 1250
    gradient_steps: 3
  - eval_average: 0.005
    epsilon_min: 0.1
    learning_rate: 0.0028338929711715878
    target_update: 1250
    gradient_steps: 4
