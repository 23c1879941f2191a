# Ours: target network, double DQN, Huber loss, 3-step returns, bootstrapping through truncation; measured times in docs/benchmarks.md.
# Its values are the defaults of lunar_dqn.config.Config (one place for each default), so
# this file changes nothing. `lunar-dqn config show --preset default` prints them all.
{}
