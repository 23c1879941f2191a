# fast (src/lunar_dqn/presets/fast.yaml) with its evaluations, keep_best and test on a Polyak average of
# the online weights at eval_average 0.002 (about the last 500 gradient steps): tune_steady's trial 4,
# the one config of its 6 that solved all 12 of its tuning seeds (320-331), at a mean of 76.7k env
# steps; fast itself solved 7 of 12 there, fast + eval_average 0.005 (fast_avg.yaml) 10 of 12
# (docs/tuning.md, "Steady"). The held-out check: benchmarks/time_to_solve.py --candidate.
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
eval_average: 0.002
