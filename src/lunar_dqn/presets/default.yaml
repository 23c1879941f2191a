# Ours: target network, double DQN, Huber loss, bootstrapping through truncation; lands in about a minute on a laptop.
# Its values are the defaults of lunar_dqn.config.Config (one place for each default), so
# this file changes nothing. `lunar-dqn config show --preset default` prints them all.
{}
