study: tune_tick
storage: null
seeds: 5
set: {}
spec:
  name: tune_tick
  preset: default
  overrides:
    seed: 300
    env_steps: 100000
    eval_every: 10000
    eval_episodes: 50
    test_trials: 1
    test_episodes: 100
  space:
    hidden_sizes:
      choice:
      - - 64
        - 64
      - - 128
        - 64
      - - 128
        - 128
      - - 256
        - 128
    batch_size:
      choice:
      - 32
      - 64
      - 128
    gradient_steps:
      int:
      - 1
      - 4
    learning_rate:
      log_uniform:
      - 0.0003
      - 0.003
    target_update:
      int:
      - 250
      - 2000
      step: 250
    n_step:
      choice:
      - 1
      - 3
      - 5
  objective: steps_to_solve
  seeds: 5
  trials: 14
  sampler:
    name: tpe
    seed: 0
    n_startup_trials: 6
  pruner: none
  enqueue:
  - hidden_sizes:
    - 256
    - 128
    batch_size: 64
    gradient_steps: 4
    learning_rate: 0.001
    target_update: 500
    n_step: 3
