# fast (src/lunar_dqn/presets/fast.yaml) with its evaluations, keep_best and test on a Polyak average of
# the online weights (eval_average 0.005, about the last 200 gradient steps): tune_stable's trial 2,
# one of its two trials that solved all 8 tuning seeds, and the one that differs from fast in that
# alone (docs/tuning.md, "Stable"). The held-out check: benchmarks/time_to_solve.py --candidate.
num_envs: 8
train_every: 8
gradient_steps: 3
hidden_sizes: [64, 64]
layer_norm: true
dueling: true
n_step: 2
learning_rate: 2.8338929711715878e-3
target_update: 1250
epsilon_fraction: 0.16122554440795056
eval_average: 0.005
