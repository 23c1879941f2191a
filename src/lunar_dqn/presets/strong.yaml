# Strong: the long training for the best final test: 256/128, one env, 3-step returns, 400k env steps, nearly greedy late (measured in docs/benchmarks.md).
# It is the default of before issue 44 (one env, 256/128, 3-step returns, 4 gradient steps every
# 4 env steps, target 500, ε over 15% of the budget, no stop at a solve), which these first
# lines pin now that the default is the fast regime; then what it changed from that and why:
#  - env_steps 400k (default 120k) and learning_rate 5e-4 (default 1e-3): the default's test
#    score still rises after it solves; the shipped lander (400k steps, 5e-4) scored 281.3;
#  - epsilon_min 0.01 (default 0.1): late exploration costs the fine control a high score
#    needs, and with 3-step returns a near-greedy behaviour policy keeps the targets nearly on-policy;
#  - memory_size 200k (default 50k): keeps early crashes in the memory, so that a good lander
#    does not forget what not to do;
#  - a greedy 100-episode evaluation every 20k (20 in all), the best one's weights tested.
num_envs: 1
hidden_sizes: [256, 128]
layer_norm: false
dueling: false
train_every: 4
gradient_steps: 4
n_step: 3
target_update: 500
epsilon_steps: null
eval_average: 0.0
stop_when_solved: false
confirm_margin: 0.0
env_steps: 400000
learning_rate: 5.0e-4
epsilon_min: 0.01
memory_size: 200000
eval_every: 20000
eval_episodes: 100
