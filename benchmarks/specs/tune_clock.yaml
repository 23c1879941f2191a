# Retuning the default for the clock once the gradient step is compiled (issue 10, item 5): each
# variant changes the network size or n-step returns. Seeds 100-104 are tuning's own: the
# time-to-solve benchmark uses seeds 1000+, and no test seed takes part in a choice.
#   lunar-dqn experiment run benchmarks/specs/tune_clock.yaml --out runs/tune-clock
#   python benchmarks/tune_speed.py runs/tune-clock --name tune_clock
name: tune_clock
title: Default preset variants for time to solve, compiled step
description: default vs smaller networks and n-step returns (x 5 seeds, 100k steps)
paper: false
preset: default
seeds: 5
overrides: {seed: 100, env_steps: 100000, eval_every: 10000, eval_episodes: 100, test_trials: 2, test_episodes: 100}
variants:
  - {label: default, set: {n_step: 1}}       # the default when this ran: one-step targets
  - {label: n_step 3, set: {n_step: 3}}
  - {label: 128/64 net, set: {hidden_sizes: [128, 64], n_step: 1}}
  - {label: 128/64 net + n_step 3, set: {hidden_sizes: [128, 64], n_step: 3}}
  - {label: 64/64 net + n_step 3, set: {hidden_sizes: [64, 64], n_step: 3}}
