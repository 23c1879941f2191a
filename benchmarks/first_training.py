"""The first training a user runs, timed as they would meet it: `make train`'s command
(``lunar-dqn train --preset default``, installed) on seeds no choice was tuned on, one at a time,
each a fresh process. Per seed: the wall seconds of the whole command (start-up, the compiled
step, training, evaluations, confirmation and the paper's 10 x 100 test), why training stopped
and at how many env steps, and the test's mean of the weights it ships (landed: >= 200).

    python benchmarks/first_training.py --seed-base 2000 --seeds 10            # the issue 44 goal
    python benchmarks/first_training.py --seeds 1 --set env_steps=3000 --no-write   # a smoke test

The table goes to docs/benchmarks.md (replacing this script's older one) with the commit, the
CPU and the load of other processes while it ran. Runs write under runs/first_training/.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

from _report import ROOT, Load, command_line, machine, publish

TITLE = "The first training: `make train`'s command on held-out seeds"


def one(seed: int, sets: list[str], out: Path) -> dict:
    """Run ``lunar-dqn train --preset default --seed SEED`` in a fresh process; its wall seconds,
    the other processes' load meanwhile, and test.json's first agent."""
    if out.exists():
        shutil.rmtree(out)
    command = [str(Path(sys.executable).with_name("lunar-dqn")), "train", "--preset", "default", "--seed", str(seed),
               "--out", str(out), "--no-progress", *[f"--set={s}" for s in sets]]
    load, began = Load(), time.monotonic()
    done = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    wall = time.monotonic() - began
    if done.returncode != 0:
        raise SystemExit(f"seed {seed}: exit {done.returncode}: {done.stderr.strip().splitlines()[-1:]}")
    entry = json.loads((out / "test.json").read_text())["agents"][0]
    return {"seed": seed, "wall_s": wall, "load": load.others(), "mean": float(entry["mean"]),
            "stop_reason": entry.get("stop_reason", "budget"), "env_steps": int(entry["env_steps"]),
            "train_wall_s": float(json.loads((out / "test.json").read_text())["wall_s"])}


def table(rows: list[dict], label: str = "") -> str:
    """The markdown block of the runs ``rows`` (``label``: a heading of its own)."""
    walls = [r["wall_s"] for r in rows]
    landed = sum(r["mean"] >= 200 for r in rows)
    lines = [f"## {TITLE}" + (f", {label}" if label else ""), "", f"`{command_line()}` on {machine()}.", "",
             f"**{landed} of {len(rows)} landed** (the paper's test of the weights each run ships, >= 200); "
             f"wall per run: median {statistics.median(walls):.0f} s, max {max(walls):.0f} s "
             f"(the whole command: start-up, compile, training, evaluations, confirmation, the 10 x 100 test).", "",
             "| seed | wall s | run's own clock s | stopped | env steps | test mean (10 x 100) "
             "| other processes' load |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['seed']} | {r['wall_s']:.0f} | {r['train_wall_s']:.0f} | {r['stop_reason']} | "
                     f"{r['env_steps']:,} | {r['mean']:.1f} | {r['load']:.2f} cores |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed-base", type=int, default=2000, help="first seed (held out: name it in docs/tuning.md)")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--no-write", action="store_true", help="print the table only")
    parser.add_argument("--label", default="", help="a table of its own, e.g. 'both cores' (its heading says it)")
    args = parser.parse_args()
    rows = []
    for i in range(args.seeds):
        rows.append(one(args.seed_base + i, args.sets, ROOT / "runs" / "first_training" / f"seed{args.seed_base + i}"))
        r = rows[-1]
        print(f"seed {r['seed']}: {r['wall_s']:.0f} s, {r['stop_reason']} at {r['env_steps']:,}, "
              f"test {r['mean']:.1f}", flush=True)
    publish(table(rows, args.label), write=not args.no_write)


if __name__ == "__main__":
    main()
