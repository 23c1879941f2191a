"""lunar-dqn: Deep Q-Learning on Gymnasium's Lunar Lander, trained as batched populations.

Python API::

    import lunar_dqn
    config = lunar_dqn.make_config("default", overrides={"env_steps": 50_000})
    result = lunar_dqn.train(config, "runs/demo", seeds=3)
    policy = lunar_dqn.load("runs/demo", agent=0)
    action = policy(obs)                      # obs: np.ndarray (8,) -> int
    summary = lunar_dqn.evaluate(policy)[0]   # 10 trials x 100 greedy episodes
"""

__version__ = "0.1.0"

from lunar_dqn.config import Config, make_config, make_configs  # noqa: E402
from lunar_dqn.errors import LunarDQNError  # noqa: E402
from lunar_dqn.policy import Policy, evaluate, load  # noqa: E402
from lunar_dqn.train import TrainResult, resume, train  # noqa: E402

__all__ = ["Config", "LunarDQNError", "Policy", "TrainResult", "evaluate", "load", "make_config",
           "make_configs", "resume", "train", "__version__"]
