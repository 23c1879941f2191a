"""What every benchmark does with its table: names the command that made it and appends it to
docs/benchmarks.md."""

from __future__ import annotations

import os
import shlex
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent.parent / "docs" / "benchmarks.md"


def command_line() -> str:
    """This invocation as one could type it again from the repository root."""
    script = os.path.relpath(sys.argv[0], DOCS.parent.parent)
    return "python " + " ".join(shlex.quote(a) for a in [script, *sys.argv[1:]])


def publish(block: str, write: bool = True) -> None:
    """Print ``block`` and, unless told not to, append it to docs/benchmarks.md."""
    print(block)
    if write:
        with DOCS.open("a") as handle:
            handle.write(block)
