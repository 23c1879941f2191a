# Trains the shipped lander again, bit for bit on the same machine type:
#   lunar-dqn train --config src/lunar_dqn/pretrained/train.yaml
# checked by: python tools/check_pretrained_retrain.py
env_id: LunarLander-v3
env_kwargs: {}
seed: 600
hidden_sizes:
- 256
- 128
layer_norm: false
dueling: false
learning_rate: 0.0005
learning_rate_schedule: constant
learning_rate_floor: 0.1
adam_betas:
- 0.9
- 0.999
adam_eps: 1.0e-08
gamma: 0.99
epsilon_schedule: linear
epsilon_start: 1.0
epsilon_min: 0.01
epsilon_decay: 0.998
epsilon_fraction: 0.15
memory_size: 200000
batch_size: 64
learning_starts: 1000
train_every: 4
gradient_steps: 4
n_step: 3
target_update: 500
target_tau: 1.0
double_dqn: true
loss: huber
divergence_loss: 10000000000.0
max_grad_norm: 10.0
truncation: bootstrap
episodes: null
env_steps: 400000
stop_mean_reward: null
eval_every: 20000
eval_episodes: 100
keep_best: true
eval_average: 0.0
eval_epsilon: 0.0
test_trials: 10
test_episodes: 100
capture_video: false
video_every: 1
checkpoint_every: 50
device: auto
compile: auto
# keys added after it was trained, at the values it trained with (the defaults changed since)
num_envs: 1
epsilon_steps: null
stop_when_solved: false
confirm_margin: 0.0
