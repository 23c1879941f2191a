# Strong: the default trained for 400k env steps, at half its learning rate, nearly greedy late in training, for the best final test (measured in docs/benchmarks.md).
# What it changes from `default` and why:
#  - env_steps 400k (default 120k) and learning_rate 5e-4 (default 1e-3): the default's test
#    score still rises after it solves; the shipped lander (400k steps, 5e-4) scored 281.3;
#  - epsilon_min 0.01 (default 0.1): late exploration costs the fine control a high score
#    needs, and with 3-step returns a near-greedy behaviour policy keeps the targets nearly on-policy;
#  - memory_size 200k (default 50k): keeps early crashes in the memory, so that a good lander
#    does not forget what not to do;
#  - a greedy 100-episode evaluation every 20k (20 in all), the best one's weights tested.
env_steps: 400000
learning_rate: 5.0e-4
epsilon_min: 0.01
memory_size: 200000
eval_every: 20000
eval_episodes: 100
