"""Saying at once that a Ctrl-C was heard (issue 46: a Ctrl-C at 15 s took effect at 55.5 s with no
word). The library's signal handlers (the training loop's, the worker pool's) call
:func:`requested`; a front end that shows progress registers what to say with :func:`acknowledge`.
The library itself never prints, and a process with nothing registered (a worker) says nothing.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from collections.abc import Callable, Iterator
from typing import IO, Any

STOPPING_NOTE = "stopping after the current step… (runs checkpoint first; that can take a moment)"

_listeners: list[tuple[str, IO[str] | None]] = []
_said: set[int] = set()  # signals acknowledged during the current listener's life


def requested(signum: int) -> None:
    """A stop signal arrived (called from a signal handler): print the registered note, once per
    signal kind. Written straight to the file descriptor, so that a signal arriving while the
    display writes cannot hit a reentrant buffered write."""
    if not _listeners or signum in _said:
        return
    _said.add(signum)
    note, stream = _listeners[-1]
    stream = stream if stream is not None else sys.stderr
    text = note + "\n"
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):  # a StringIO (tests), a closed stream
        fd = None
    if fd is None:
        with contextlib.suppress(Exception):
            stream.write(text)
            stream.flush()
        return
    with contextlib.suppress(OSError):
        os.write(fd, (("\n" if os.isatty(fd) else "") + text).encode())  # below a bar, not inside it


@contextlib.contextmanager
def acknowledge(enabled: bool = True, note: str = STOPPING_NOTE, stream: IO[str] | None = None) -> Iterator[None]:
    """For the ``with``: a stop signal prints ``note`` on ``stream`` (default stderr) at once;
    nothing unless ``enabled`` (``--no-progress``)."""
    if not enabled:
        yield
        return
    _listeners.append((note, stream))
    _said.clear()
    try:
        yield
    finally:
        _listeners.pop()
        _said.clear()


def catch_signals(handler: Callable[[int, Any], None]) -> dict[int, Any]:
    """Install ``handler`` for SIGINT and SIGTERM; returns the handlers it replaced (none outside
    the main thread, where signals are left alone)."""
    old = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            old[sig] = signal.signal(sig, handler)
    except ValueError:  # not the main thread
        pass
    return old
