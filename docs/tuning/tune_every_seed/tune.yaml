study: tune_every_seed
storage: null
seeds: 8
set: {}
spec:
  name: tune_every_seed
  preset: default
  overrides:
    seed: 310
    env_steps: 100000
    eval_every: 10000
    eval_episodes: 30
    test_trials: 1
    test_episodes: 50
  space:
    num_envs:
      choice:
      - 4
      - 8
      - 16
    train_every:
      choice:
      - 4
      - 8
      - 16
    gradient_steps:
      int:
      - 2
      - 6
    batch_size:
      choice:
      - 64
      - 128
    learning_rate:
      log_uniform:
      - 0.001
      - 0.004
    n_step:
      int:
      - 2
      - 3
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
      - 500
      - 2000
      step: 250
    hidden_sizes:
      choice:
      - - 64
        - 64
      - - 128
        - 128
    epsilon_fraction:
      uniform:
      - 0.08
      - 0.25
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
  - num_envs: 8
    train_every: 8
    gradient_steps: 3
    batch_size: 64
    learning_rate: 0.0028338929711715878
    n_step: 2
    layer_norm: true
    dueling: true
    target_update: 1250
    hidden_sizes:
    - 64
    - 64
    epsilon_fraction: 0.16122554440795056
  - num_envs: 8
    train_every: 8
    gradient_steps: 5
    batch_size: 64
    learning_rate: 0.0023316122773066723
    n_step: 3
    layer_norm: false
    dueling: true
    target_update: 750
    hidden_sizes:
    - 64
    - 64
    epsilon_fraction: 0.1264287972197424
  - num_envs: 8
    train_every: 8
    gradient_steps: 5
    batch_size: 64
    learning_rate: 0.0037641816975886567
    n_step: 2
    layer_norm: true
    dueling: true
    target_update: 2000
    hidden_sizes:
    - 64
    - 64
    epsilon_fraction: 0.23398861289981876
