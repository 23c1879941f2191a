# Tuning the default preset for wall-clock to a solved lander (issue 4): each variant changes the
# default in one way that cuts the compute per environment step or the steps needed.
#   lunar-dqn experiment run benchmarks/specs/tune_speed.yaml --out runs/tune-speed --workers 1
#   python benchmarks/tune_speed.py runs/tune-speed
name: tune_speed
title: Default preset variants for time to solve
description: default vs cheaper updates, smaller nets, fewer gradient steps (x 3 seeds, 100k steps)
paper: false
preset: default
seeds: 3
overrides: {env_steps: 100000, eval_every: 10000, eval_episodes: 100, test_trials: 1, test_episodes: 100}
variants:
  - {label: default, set: {}}
  - {label: 2 gradient steps per 4 env steps, set: {gradient_steps: 2}}
  - {label: 2 gradient steps + lr 2e-3, set: {gradient_steps: 2, learning_rate: 2.0e-3}}
  - {label: batch 32, set: {batch_size: 32}}
  - {label: 128/64 net, set: {hidden_sizes: [128, 64]}}
  - {label: 64/64 net, set: {hidden_sizes: [64, 64]}}
