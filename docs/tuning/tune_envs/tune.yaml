study: tune_envs
storage: null
seeds: 5
set: {}
spec:
  name: tune_envs
  preset: default
  overrides:
    seed: 300
    env_steps: 100000
    eval_every: 5000
    eval_episodes: 30
    test_trials: 1
    test_episodes: 50
  space:
    num_envs:
      choice:
      - 1
      - 4
      - 8
      - 16
      - 32
    train_every:
      choice:
      - 4
      - 8
      - 16
      - 32
    gradient_steps:
      int:
      - 1
      - 4
    batch_size:
      choice:
      - 64
      - 128
      - 256
    learning_rate:
      log_uniform:
      - 0.0003
      - 0.003
    n_step:
      int:
      - 1
      - 5
    layer_norm:
      choice:
      - false
      - true
    dueling:
      choice:
      - false
      - true
    target_update:
      int:
      - 250
      - 2000
      step: 250
    hidden_sizes:
      choice:
      - - 64
        - 64
      - - 128
        - 128
      - - 256
        - 128
      - - 256
        - 256
    epsilon_fraction:
      uniform:
      - 0.05
      - 0.3
  objective: clock_to_solve
  clock_limit_s: 60
  seeds: 5
  trials: 30
  sampler:
    name: tpe
    seed: 0
    n_startup_trials: 10
  pruner: none
  enqueue:
  - num_envs: 1
    train_every: 4
    gradient_steps: 4
    batch_size: 64
    learning_rate: 0.001
    n_step: 3
    layer_norm: false
    dueling: false
    target_update: 500
    hidden_sizes:
    - 256
    - 128
    epsilon_fraction: 0.15
  - num_envs: 16
    train_every: 16
    gradient_steps: 4
    batch_size: 256
    learning_rate: 0.001
    n_step: 3
    layer_norm: false
    dueling: false
    target_update: 500
    hidden_sizes:
    - 256
    - 128
    epsilon_fraction: 0.15
