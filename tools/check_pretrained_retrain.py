"""Check that training the shipped lander's config alone gives the shipped weights bit for bit.

Trains ``src/lunar_dqn/pretrained/train.yaml`` (the chosen candidate's whole config, 400k env
steps: about 20 minutes on one core here) as one agent into a temporary directory, then compares
its model file with ``src/lunar_dqn/pretrained/model.safetensors`` (``torch.equal``) and its test
with the shipped ``test.json``. Prints one line per check; exits 0 when all hold, 1 otherwise.
Bit-identity is expected on the same machine type and PyTorch version only.

    OMP_NUM_THREADS=1 python tools/check_pretrained_retrain.py [--keep runs/pretrained-retrain]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import torch

import lunar_dqn
from lunar_dqn.io import rundir

FOLDER = Path(__file__).resolve().parent.parent / "src" / "lunar_dqn" / "pretrained"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", type=Path, default=None, help="train into this new directory and keep it")
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = lunar_dqn.make_config(config_file=str(FOLDER / "train.yaml"))
    shipped = lunar_dqn.load("pretrained")
    stored = rundir.read_test(FOLDER)["agents"][0]
    with tempfile.TemporaryDirectory() as tmp:
        out = args.keep or Path(tmp) / "run"
        result = lunar_dqn.train(config, out)
        retrained = lunar_dqn.load(out)
    checks = {
        "config equals the shipped config": retrained.config == shipped.config,
        "weights equal the shipped weights (torch.equal)": torch.equal(retrained.theta, shipped.theta),
        "test rewards equal the shipped test.json": result.tests[0] is not None
        and result.tests[0]["rewards"] == stored["rewards"],
    }
    for what, ok in checks.items():
        print(f"{'ok' if ok else 'FAILED'}: {what}")
    if result.tests[0] is not None:
        print(f"retrained test mean {result.tests[0]['mean']:.2f}, shipped {stored['mean']:.2f}; "
              f"torch {torch.__version__}")
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
