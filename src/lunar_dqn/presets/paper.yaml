# The paper's Algorithm 1 as its published code ran it (256/128, no target network, MSE, 2000 episodes).
# Where the paper's text and code disagree, this follows the code (it produced the figures):
#  - ε is multiplied by ε_decay once per *episode* (the text says per transition);
#  - the 1000-step time limit counts as terminal (old gym `done`).
# The code's MSE averages over all 4 outputs with non-taken actions targeting themselves, i.e.
# our per-sample squared TD error divided by 4; with Adam that constant factor only rescales ε_adam.
num_envs: 1
hidden_sizes: [256, 128]
layer_norm: false
dueling: false
learning_rate: 1.0e-4
adam_betas: [0.9, 0.98]
adam_eps: 1.0e-8
gamma: 0.99
epsilon_schedule: per_episode
epsilon_start: 1.0
epsilon_decay: 0.998
epsilon_min: 0.0
memory_size: 65536
batch_size: 32
learning_starts: 64
train_every: 1
gradient_steps: 1
n_step: 1                 # one-step TD targets
target_update: 0          # no target network: r + γ·max Q(s') from the online network
double_dqn: false
loss: mse
max_grad_norm: 0          # no clipping
truncation: terminal
episodes: 2000
env_steps: null
eval_every: 0             # the paper evaluated only at the end
stop_when_solved: false   # and trained its whole budget
confirm_margin: 0.0       # (unused: no stop at a solve)
eval_average: 0.0
epsilon_steps: null       # (unused: ε decays per episode)
keep_best: false          # and tested its last weights
checkpoint_every: 100
