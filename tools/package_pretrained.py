"""Package one agent of a finished run as the pretrained lander shipped in lunar_dqn/pretrained/.

Each agent of the run already holds the weights of its best periodic evaluation (keep_best). The
shipped agent is the one with the best mean over fresh validation episodes (seeds disjoint from
training, from the periodic evaluations and from the test), never the one with the best test,
so the shipped test.json stays an honest, unseen-seed measurement of the chosen weights.

    python tools/train_pretrained.py runs/pretrained-candidates
    python tools/package_pretrained.py runs/pretrained-candidates
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import yaml

import lunar_dqn
from lunar_dqn import __version__
from lunar_dqn.core.evaluate import validate
from lunar_dqn.io import rundir
from lunar_dqn.io.checkpoint import save_model

DEST = Path(__file__).resolve().parent.parent / "src" / "lunar_dqn" / "pretrained"
TRAIN = "train.yaml"  # every config value of the shipped agent, for `lunar-dqn train --config`


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a finished run directory")
    parser.add_argument("--episodes", type=int, default=500, help="validation episodes per agent")
    args = parser.parse_args()
    policy = lunar_dqn.load(args.run)
    tests = rundir.read_test(args.run)["agents"]
    means = validate(policy, args.episodes)
    for k, mean in enumerate(means):
        print(f"agent {k} (seed {policy.configs[k].seed}): validation mean {mean:.1f}")
    k = int(np.nanargmax(means))
    chosen = policy.agent(k)
    test = tests[k]
    DEST.mkdir(exist_ok=True)
    save_model(DEST / rundir.MODEL, chosen.theta, chosen.layout.sizes, chosen.configs)
    config = {"lunar_dqn_version": __version__, "agents": [chosen.config.to_dict()]}
    rundir.write_atomic(DEST / rundir.CONFIG, yaml.safe_dump(config, sort_keys=False).encode())
    recipe = yaml.safe_dump(chosen.config.to_dict(), sort_keys=False)
    rundir.write_atomic(DEST / TRAIN, ("# Trains the shipped lander again, bit for bit on the same machine type:\n"
                                       f"#   lunar-dqn train --config src/lunar_dqn/pretrained/{TRAIN}\n"
                                       "# checked by: python tools/check_pretrained_retrain.py\n" + recipe).encode())
    chosen_by = (f"best greedy mean over {args.episodes} validation episodes ({means[k]:.1f}) among the "
                 f"{len(means)} agents of the run, each holding its best periodic evaluation's weights")
    # every candidate's test, recorded for the README but never used in the choice
    candidates = [{"agent": i, "seed": c.seed, "learning_rate": c.learning_rate,
                   "validation_mean": round(float(means[i]), 2),
                   "test_mean": None if tests[i].get("mean") is None else round(float(tests[i]["mean"]), 2)}
                  for i, c in enumerate(policy.configs)]
    rundir.write_json(DEST / rundir.TEST, {"source_run": args.run.name, "source_agent": k, "chosen_by": chosen_by,
                                           "validation_means": [round(float(m), 2) for m in means],
                                           "candidates": candidates, "agents": [{**test, "agent": 0}]})
    for c in candidates:
        print(f"candidate {c['agent']} (seed {c['seed']}, lr {c['learning_rate']}): validation mean "
              f"{c['validation_mean']}, test mean {c['test_mean']}")
    print(f"packaged agent {k} (seed {chosen.config.seed}): test mean {test['mean']:.1f} over "
          f"{test['trials']} x {test['episodes_per_trial']} episodes")


if __name__ == "__main__":
    main()
