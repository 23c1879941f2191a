# The tune_default study's best trial against the default on 5 seeds (issue 11, "use it" 1): one
# seed per trial could not tell them apart. Seeds 100-104 and the settings of tune_clock.yaml.
#   lunar-dqn experiment run benchmarks/specs/tune_confirm.yaml --out runs/tune-confirm
#   python benchmarks/tune_speed.py runs/tune-confirm --name tune_confirm
name: tune_confirm
title: The tuning study's best trial against the default, 5 seeds
description: default vs tune_default's trial 12 (x 5 seeds, 100k steps)
paper: false
preset: default
seeds: 5
overrides: {seed: 100, env_steps: 100000, eval_every: 10000, eval_episodes: 100, test_trials: 2, test_episodes: 100}
variants:
  - {label: default, set: {}}
  - {label: study trial 12, set: {learning_rate: 4.778e-4, target_update: 1100, epsilon_fraction: 0.1419, gamma: 0.9859}}
