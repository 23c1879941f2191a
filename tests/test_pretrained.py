"""The lander shipped in the package: it loads, its files agree, and it lands."""

from __future__ import annotations

import json
import subprocess
import sys
from importlib import resources

import pytest
import yaml

import lunar_dqn
from lunar_dqn.config import Config

FOLDER = resources.files("lunar_dqn") / "pretrained"


def test_pretrained_loads_and_its_config_matches_the_files():
    policy = lunar_dqn.load("pretrained")
    assert policy.num_agents == 1
    shipped = yaml.safe_load((FOLDER / "config.yaml").read_text())["agents"][0]
    assert policy.config == Config.from_dict(shipped)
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
    proc = subprocess.run([sys.executable, "-m", "lunar_dqn.cli", "evaluate", "--pretrained", "--trials", "1",
                           "--episodes", "2", "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert len(json.loads(proc.stdout)["agents"]) == 1
    out = tmp_path / "landing.gif"
    proc = subprocess.run([sys.executable, "-m", "lunar_dqn.cli", "record", "--pretrained", "--out", str(out),
                           "--fps", "5"], capture_output=True, text=True)
    assert proc.returncode == 0 and out.stat().st_size > 10_000, proc.stderr


def test_pretrained_weights_give_the_stored_test_rewards():
    # recompute a fixed part of the shipped test from model.safetensors: the first 20 episodes of
    # trial 0 (test seeds 0-19 of seed set 0) must give the rewards test.json stores (rounded to 4 decimals)
    stored = json.loads((FOLDER / "test.json").read_text())["agents"][0]
    assert stored["test_seed"] == 0 and stored["epsilon"] == 0.0
    summary = lunar_dqn.evaluate(lunar_dqn.load("pretrained"), trials=1, episodes=20, seed=0)[0]
    assert summary["rewards"][0] == pytest.approx(stored["rewards"][0][:20], abs=1e-3)
