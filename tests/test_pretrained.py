"""The lander shipped in the package: it loads, its files agree, and it lands."""

from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest
import yaml
from conftest import run_cli

import lunar_dqn
from lunar_dqn.config import Config

FOLDER = resources.files("lunar_dqn") / "pretrained"


def test_pretrained_loads_and_its_config_matches_the_files():
    policy = lunar_dqn.load("pretrained")
    assert policy.num_agents == 1
    shipped = yaml.safe_load((FOLDER / "config.yaml").read_text())["agents"][0]
    assert policy.config == Config.from_saved(shipped)  # keys added since: the values it trained with
    test = json.loads((FOLDER / "test.json").read_text())["agents"][0]
    assert test["trials"] == 10 and test["episodes_per_trial"] == 100 and test["epsilon"] == 0.0
    assert test["mean"] >= 270, test["mean"]  # the bar for the shipped lander (it scores 281.3)
    assert test["env_steps"] == policy.config.env_steps


def test_pretrained_training_recipe_gives_its_config():
    # train.yaml is what `lunar-dqn train --config` needs to train the shipped agent again
    recipe = lunar_dqn.make_config(config_file=str(FOLDER / "train.yaml"))
    assert recipe == lunar_dqn.load("pretrained").config


def test_pretrained_lands_on_fixed_unseen_seeds():
    summary = lunar_dqn.evaluate(lunar_dqn.load("pretrained"), trials=1, episodes=8, seed=3)[0]
    assert summary["mean"] >= 200, summary["trial_means"]


def test_pretrained_from_the_command_line(tmp_path):
    proc = run_cli("evaluate", "--pretrained", "--trials", "1", "--episodes", "2", "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["agents"] == lunar_dqn.evaluate(lunar_dqn.load("pretrained"), 1, 2)
    out = tmp_path / "landing.gif"  # through the entry point: test_render.py runs record in this process
    proc = run_cli("record", "--pretrained", "--out", out, "--fps", "5", entry_point=True)
    assert proc.returncode == 0 and out.stat().st_size > 10_000, proc.stderr


def test_pretrained_weights_give_the_stored_test_rewards():
    # recompute a fixed part of the shipped test from model.safetensors: the first 20 episodes of
    # trial 0 (test seeds 0-19 of seed set 0) must give the rewards test.json stores (rounded to 4
    # decimals). Another CPU's matmul kernels round differently, and where two actions' values
    # nearly tie that can flip one action and change an episode from there on (an AMD EPYC here
    # gives episode 13 as 288.47 where the shipped test, trained elsewhere, has 289.16); so most
    # episodes, not all, must match: other weights match none.
    stored = json.loads((FOLDER / "test.json").read_text())["agents"][0]
    assert stored["test_seed"] == 0 and stored["epsilon"] == 0.0
    summary = lunar_dqn.evaluate(lunar_dqn.load("pretrained"), trials=1, episodes=20, seed=0)[0]
    same = [abs(a - b) <= 1e-3 for a, b in zip(summary["rewards"][0], stored["rewards"][0][:20], strict=True)]
    assert sum(same) >= 17, (summary["rewards"][0], stored["rewards"][0][:20])


def test_validate_is_the_greedy_mean_over_the_validation_seeds():
    import gymnasium as gym

    from lunar_dqn.core.evaluate import validate, validation_seeds

    policy = lunar_dqn.load("pretrained")
    env = gym.make("LunarLander-v3")
    returns = []
    for seed in validation_seeds(3):
        obs, _ = env.reset(seed=int(seed))
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            total, done = total + float(reward), terminated or truncated
        returns.append(total)
    assert validate(policy, 3)[0] == pytest.approx(np.mean(returns), abs=1e-6)
