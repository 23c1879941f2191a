"""Command-line start-up: wall seconds of ``lunar-dqn --help``, ``--version``, ``config show`` and
one bad-input refusal, each a fresh ``python -m lunar_dqn.cli`` process, for this checkout and
for a baseline checkout (another commit's ``src/``, e.g. a ``git worktree``), run in turn (base,
this, base, this, ...) so that drift in the machine's load hits both alike. Appends the table, its
command and the CPU to docs/benchmarks.md.

    git worktree add /tmp/cli-base b6924f2
    python benchmarks/cli_start.py --base /tmp/cli-base --repeats 7
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time
from datetime import date
from pathlib import Path

from _report import ROOT, command_line, cpu_model, publish

COMMANDS = (["--help"], ["--version"], ["config", "show"], ["train", "--gamma", "2"])  # the last: a refusal


def time_once(src: Path, args: list[str]) -> float:
    """Wall seconds of one ``python -m lunar_dqn.cli ARGS`` with ``src`` first on the path."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    began = time.perf_counter()
    subprocess.run([sys.executable, "-m", "lunar_dqn.cli", *args], env=env, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, check=False)
    return time.perf_counter() - began


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--base", type=Path, required=True, help="a checkout of the baseline commit")
    parser.add_argument("--repeats", type=int, default=7, help="timed runs of each command per checkout")
    parser.add_argument("--no-docs", action="store_true", help="print the table only")
    args = parser.parse_args()
    checkouts = {"base": args.base.resolve() / "src", "this": ROOT / "src"}
    base_commit = subprocess.run(["git", "-C", str(args.base), "rev-parse", "--short=10", "HEAD"],
                                 capture_output=True, text=True).stdout.strip() or str(args.base)
    rows = []
    for cli_args in COMMANDS:
        times: dict[str, list[float]] = {name: [] for name in checkouts}
        for src in checkouts.values():  # one untimed warm-up each: the file cache
            time_once(src, cli_args)
        for _ in range(args.repeats):
            for name, src in checkouts.items():
                times[name].append(time_once(src, cli_args))
        base, this = (statistics.median(times[n]) for n in checkouts)
        shown = f"`lunar-dqn {' '.join(cli_args)}`" if cli_args != list(COMMANDS[-1]) else \
            f"a refusal (`{' '.join(cli_args)}`)"  # not a command line the docs' test should parse
        rows.append(f"| {shown} | {base:.2f} | {this:.2f} | {min(times['this']):.2f}–"
                    f"{max(times['this']):.2f} | {base / this:.1f}× |")
    block = "\n".join([
        f"## Command-line start-up ({date.today().isoformat()})",
        f"Command: `{command_line()}`. Wall seconds of a fresh `python -m lunar_dqn.cli` process, median of "
        f"{args.repeats} runs each, the baseline (commit `{base_commit}`) and this checkout alternating. "
        f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}.",
        "",
        "| command | baseline s | now s | now min–max s | faster |",
        "| --- | ---: | ---: | ---: | ---: |",
        *rows,
    ])
    publish(block, not args.no_docs)


if __name__ == "__main__":
    main()
