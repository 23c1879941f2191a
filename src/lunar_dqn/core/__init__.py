"""The RL parts of a population of K agents: networks, learning, replay, exploration, envs, acting and testing."""
