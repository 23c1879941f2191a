# best trial 1 of tuning study tune_tick: steps_to_solve 84,000 (IQM over 5 seeds)
# train it: lunar-dqn train --config runs/tune-tick/best.yaml
env_id: LunarLander-v3
env_kwargs: {}
seed: 300
hidden_sizes:
- 128
- 64
learning_rate: 0.0027592052977704327
adam_betas:
- 0.9
- 0.999
adam_eps: 1.0e-08
gamma: 0.99
epsilon_schedule: linear
epsilon_start: 1.0
epsilon_min: 0.1
epsilon_decay: 0.998
epsilon_fraction: 0.15
memory_size: 50000
batch_size: 64
learning_starts: 1000
train_every: 4
gradient_steps: 4
n_step: 1
target_update: 1000
target_tau: 1.0
double_dqn: true
loss: huber
divergence_loss: 10000000000.0
max_grad_norm: 10.0
truncation: bootstrap
episodes: null
env_steps: 100000
stop_mean_reward: null
eval_every: 10000
eval_episodes: 50
keep_best: true
eval_epsilon: 0.0
test_trials: 1
test_episodes: 100
capture_video: false
video_every: 1
checkpoint_every: 50
device: auto
compile: auto
