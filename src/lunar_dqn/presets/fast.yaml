# Fast: the default's budget and evaluations with the regime that study tune_envs found for the
# clock (docs/tuning.md, "envs as an axis"): each env step costs about a quarter of the default's.
# What it changes from `default` and why:
#  - num_envs 8, train_every 8, gradient_steps 3: 8 envs stepped at once, a learner phase of 3
#    gradient steps of batch 64 every 8 env steps (replay ratio 24 against the default's 64);
#  - hidden_sizes 64/64 with layer_norm and dueling, n_step 2, learning_rate 2.83e-3,
#    target_update 1250, epsilon_fraction 0.161: trial 18 of the study, its best.
# On 5 held-out seeds (1000-1004, `benchmarks/time_to_solve.py --candidate`, AMD EPYC, one core,
# 100k budget) it solved 4 of 5 at a median of 23 s against the default's 3 of 5 at 88 s (ratio
# 0.27x [95% CI 0.23, 0.41]), the tested weights' test IQM the same (211.5 against 211.6); its last
# weights tested lower (161.0 against 179.4), so keep keep_best on.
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
