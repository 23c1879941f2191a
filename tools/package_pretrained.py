"""Package one agent of a finished run as the pretrained lander shipped in lunar_dqn/pretrained/.

The agent is chosen by its best periodic evaluation (on evaluation seeds), never by the final
test, so the shipped test.json stays an honest, unseen-seed measurement of the chosen weights.

    lunar-dqn train --preset default --seeds 4 --set env_steps=250000 --out runs/pretrained-train
    python tools/package_pretrained.py runs/pretrained-train
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import yaml

import lunar_dqn
from lunar_dqn import __version__, rundir
from lunar_dqn.checkpoint import save_model

DEST = Path(__file__).resolve().parent.parent / "src" / "lunar_dqn" / "pretrained"


def main(run: Path) -> None:
    with (run / rundir.EVALUATIONS).open() as handle:
        rows = list(csv.DictReader(handle))
    best = max(rows, key=lambda r: float(r["mean_reward"]))
    k = int(best["agent"])
    policy = lunar_dqn.load(run, agent=k)
    test = json.loads((run / rundir.TEST).read_text())["agents"][k]
    DEST.mkdir(exist_ok=True)
    save_model(DEST / rundir.MODEL, policy.theta, policy.layout.sizes, policy.configs)
    config = {"lunar_dqn_version": __version__, "agents": [policy.config.to_dict()]}
    (DEST / rundir.CONFIG).write_text(yaml.safe_dump(config, sort_keys=False))
    (DEST / rundir.TEST).write_text(json.dumps({"source_run": run.name, "source_agent": k,
                                                "chosen_by": f"best evaluation mean {float(best['mean_reward']):.1f} "
                                                             f"at env step {best['env_steps']}",
                                                "agents": [{**test, "agent": 0}]}, indent=1) + "\n")
    print(f"packaged agent {k} (seed {policy.config.seed}): test mean {test['mean']:.1f} over "
          f"{test['trials']} x {test['episodes_per_trial']} episodes")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
