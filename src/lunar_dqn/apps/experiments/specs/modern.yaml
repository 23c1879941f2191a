# Ours: from the paper's algorithm to our default preset, one change at a time.
name: modern
title: From the paper's algorithm to ours, one change at a time
description: paper -> default adding target network, double DQN, Huber loss, bootstrapping, 3-step returns, schedule
paper: false
preset: paper
seeds: 2
cumulative: true          # each variant keeps the changes of the ones before it
variants:
  - {label: paper, set: {}}
  - {label: + target network, set: {target_update: 500, target_tau: 1.0}}
  - {label: + double DQN, set: {double_dqn: true}}
  - {label: + Huber loss, set: {loss: huber, max_grad_norm: 10.0}}
  - {label: + bootstrap at time limit, set: {truncation: bootstrap}}
  - {label: + 3-step returns, set: {n_step: 3}}
  # the rest of the default preset (its optimizer, ε schedule, replay, cadence, budget): all its values
  - {label: + default schedule (= default), set: {preset: default}}
findings:
  - claim: our default beats the paper's algorithm on the test
    better: [+ default schedule (= default), paper]
  - claim: our default needs fewer environment steps to reach a 100-episode mean of 200
    faster: [+ default schedule (= default), paper]
    by: env_steps
figures:
  - {kind: box}
  - {kind: mean_curves}
