"""benchmarks/_report.py, which rewrites docs/benchmarks.md: it replaces only its own script's
older table, keeps every other section, and stamps the commit and the machine load."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

_PATH = Path(__file__).resolve().parent.parent / "benchmarks" / "_report.py"
_spec = importlib.util.spec_from_file_location("bench_report", _PATH)
report = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(report)

DOCS = """# Benchmarks

Header text.

## Throughput (2026-12-14)

old throughput

## Memory (2026-12-14)

memory table

## Old name of the throughput table (2026-12-13)

older still

## Notes (2026-12-14, written by hand)

a note
"""


def test_publish_replaces_its_own_older_tables_and_keeps_the_rest(tmp_path: Path):
    docs = tmp_path / "benchmarks.md"
    docs.write_text(DOCS)
    report.publish("## Throughput (2026-12-15)\n\nCommand: `x`  \nnew throughput\n", path=docs,
                   replaces=("Old name of the throughput table",))
    text = docs.read_text()
    assert "old throughput" not in text and "older still" not in text
    assert text.count("## Throughput") == 1 and text.rstrip().endswith("new throughput")
    for kept in ("Header text.", "## Memory (2026-12-14)\n\nmemory table", "## Notes (2026-12-14, written by hand)"):
        assert kept in text
    stamp = re.search(r"## Throughput \(2026-12-15\)\n\nCommit: `([^`]+)`; machine load: other processes used "
                      r"([0-9.]+|nan) of \d+ cores", text)
    assert stamp and re.match(r"[0-9a-f]{10}( \+ uncommitted changes)?$|unknown", stamp.group(1)), text


def test_publish_without_writing_leaves_the_file_alone(tmp_path: Path, capsys):
    docs = tmp_path / "benchmarks.md"
    docs.write_text(DOCS)
    report.publish("## Memory (2026-12-15)\n\nnew\n", write=False, path=docs)
    assert docs.read_text() == DOCS and "Commit: `" in capsys.readouterr().out
