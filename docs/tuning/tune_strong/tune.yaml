study: tune_strong
storage: null
seeds: 3
set: {}
spec:
  name: tune_strong
  preset: strong
  overrides:
    seed: 400
    eval_every: 25000
    eval_episodes: 100
    test_trials: 1
    test_episodes: 100
  space:
    env_steps:
      choice:
      - 100000
      - 150000
      - 200000
    learning_rate:
      log_uniform:
      - 0.0002
      - 0.002
    learning_rate_schedule:
      choice:
      - constant
      - linear
      - cosine
    eval_average:
      choice:
      - 0.0
      - 0.001
      - 0.005
      - 0.02
    layer_norm:
      choice:
      - false
      - true
    dueling:
      choice:
      - false
      - true
    batch_size:
      choice:
      - 64
      - 128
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
    memory_size:
      choice:
      - 50000
      - 100000
      - 200000
  objective: final_eval
  seeds: 3
  trials: 16
  sampler:
    name: tpe
    seed: 0
    n_startup_trials: 6
  pruner:
    name: median
    n_startup_trials: 3
    n_warmup_steps: 50000
  enqueue:
  - env_steps: 200000
    learning_rate: 0.0005
    learning_rate_schedule: constant
    eval_average: 0.0
    layer_norm: false
    dueling: false
    batch_size: 64
    target_update: 500
    n_step: 3
    memory_size: 200000
