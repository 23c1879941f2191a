"""What every benchmark does with its table: names the command and the commit that made it and
appends it to docs/benchmarks.md (or another file), replacing that script's older table."""

from __future__ import annotations

import os
import platform
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs" / "benchmarks.md"
_DATE = re.compile(r"\s*\(\d{4}-\d{2}-\d{2}\)\s*$")


class Load:
    """CPU that processes other than this one and its children use, from /proc/stat (Linux)."""

    def __init__(self) -> None:
        self.tick = os.sysconf("SC_CLK_TCK")
        self.start()

    def _busy_s(self) -> float:
        try:
            with open("/proc/stat") as handle:
                fields = [int(x) for x in handle.readline().split()[1:]]
        except OSError:
            return float("nan")
        idle = fields[3] + (fields[4] if len(fields) > 4 else 0)  # idle + iowait
        return (sum(fields[:8]) - idle) / self.tick  # user, nice, system, irq, softirq, steal

    @staticmethod
    def _own_s() -> float:
        t = os.times()
        return t.user + t.system + t.children_user + t.children_system

    def start(self) -> None:
        """Start (again) from now."""
        self.began = (time.monotonic(), self._busy_s(), self._own_s())

    def others(self) -> float:
        """Mean cores used by other processes since :meth:`start` (NaN without /proc/stat).
        Children count as this process's once waited for."""
        wall, busy, own = time.monotonic(), self._busy_s(), self._own_s()
        return max(0.0, (busy - self.began[1]) - (own - self.began[2])) / max(wall - self.began[0], 1e-9)


WHOLE_RUN = Load()  # from the import of this module (the benchmark's start) to its table


def command_line() -> str:
    """This invocation as one could type it again from the repository root."""
    script = os.path.relpath(sys.argv[0], ROOT)
    return "python " + " ".join(shlex.quote(a) for a in [script, *sys.argv[1:]])


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (else the platform's processor string)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> str:
    """``"<CPU model>, <cores> cores, torch <version>"``: how every table names the machine it ran on."""
    import torch

    return f"{cpu_model()}, {os.cpu_count()} cores, torch {torch.__version__}"


def commit_stamp() -> str:
    """The commit the benchmark ran at, e.g. ``e4f4e36`` or ``e4f4e36 + uncommitted changes``
    (tracked files that differ from the commit; benchmark output files aside), or ``unknown``
    outside a git checkout."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True,
                              check=True).stdout.strip()

    try:
        head = git("rev-parse", "--short=10", "HEAD")
        changed = [line for line in git("status", "--porcelain", "--untracked-files=no").splitlines()
                   if not line.endswith("docs/benchmarks.md")]
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"
    return f"{head} + uncommitted changes" if changed else head


_COMMIT_AT_START = commit_stamp()  # the code that ran, even if HEAD moves during a long benchmark


def stamp(block: str) -> str:
    """``block`` with the commit and the machine's load since the benchmark began (other
    processes' mean CPU) after its heading (its first line)."""
    heading, _, rest = block.partition("\n")
    load = (f"other processes used {WHOLE_RUN.others():.2f} of {os.cpu_count()} cores on average while it "
            "ran (/proc/stat)")
    return f"{heading}\n\nCommit: `{_COMMIT_AT_START}`; machine load: {load}.  \n{rest.lstrip()}"


def _title(heading: str) -> str:
    return _DATE.sub("", heading.strip())


def replace_section(text: str, block: str, replaces: tuple[str, ...] = ()) -> str:
    """``text`` (a markdown file of ``## `` sections) without any section whose heading, date
    aside, equals ``block``'s or one of ``replaces`` (a script's older titles), and with
    ``block`` appended: one table per script and title."""
    titles = {_title(block.partition("\n")[0][3:]), *replaces}
    parts = re.split(r"(?m)^(?=## )", text)
    kept = [p for p in parts if not (p.startswith("## ") and _title(p.partition("\n")[0][3:]) in titles)]
    body, new = "".join(kept).rstrip("\n"), block.rstrip("\n")
    return f"{body}\n\n{new}\n\n" if body else f"{new}\n\n"


def publish(block: str, write: bool = True, path: Path | None = None, replaces: tuple[str, ...] = ()) -> None:
    """Print ``block`` stamped with the commit and, unless told not to, put it in ``path``
    (docs/benchmarks.md by default) in place of the same script's older table (same heading,
    date aside, or a heading in ``replaces``)."""
    block = stamp(block)
    print(block)
    if write:
        target = path or DOCS
        old = target.read_text() if target.exists() else ""
        target.write_text(replace_section(old, block, replaces))
