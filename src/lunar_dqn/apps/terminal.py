"""Progress on the terminal, for the front ends (the CLI, the experiment runner, the tuner).

:class:`ProgressDisplay` shows ``done / total`` of one phase: a tqdm bar on a terminal or, where
the stream is not one (``| tee``, a log file, a CI job), a plain line every ``every`` seconds, so
that a redirected run is not silent for minutes and its log holds no carriage returns (tqdm has
no such mode: tqdm/tqdm#750). It never computes a rate of its own: a caller that wants one
passes it in the postfix, so it shows once. :class:`TrainingProgress` shows a training's
:class:`~lunar_dqn.training.progress.Progress` records (the training, then its final test).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from collections.abc import Callable, Mapping
from typing import IO, Any

from lunar_dqn.core.stats import MEAN_WINDOW
from lunar_dqn.training.progress import Progress

PLAIN_EVERY_S = 10.0  # seconds between plain lines when the stream is not a terminal
BATCH_ETA_AFTER = 0.02  # share of an experiment's runs (a study's trials) done before its bar estimates the time left
WRITING_NOTE = "writing the run's files (model, logs, learning curve)…"


def format_duration(seconds: float) -> str:
    """``75`` → ``"1:15"``, ``3725`` → ``"1:02:05"``; ``"?"`` for an unknown duration."""
    if not math.isfinite(seconds) or seconds < 0:
        return "?"
    m, s = divmod(int(round(seconds)), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def format_postfix(postfix: Mapping[str, Any] | None) -> str:
    """``{"ep": 52, "mean100": -180.26}`` → ``"ep 52 mean100 -180.3"`` (ints with thousands
    separators, floats to 4 significant digits, anything else as ``str``)."""
    parts = []
    for key, value in (postfix or {}).items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            text = str(value)
        elif isinstance(value, int):
            text = f"{value:,}"
        else:
            text = f"{value:.4g}" if abs(value) < 1e4 else f"{value:,.0f}"
        parts.append(f"{key} {text}")
    return " ".join(parts)


class ProgressDisplay:
    """Progress of one phase (``total`` in ``unit``, singular: "step", "trial"; shown pluralised) on
    ``stream`` (default ``sys.stderr``, looked up when first needed): a tqdm bar on a terminal, a
    plain line every ``every`` seconds otherwise, nothing unless ``enabled`` (``--no-progress``).
    ``desc`` names the phase first ("train", "test"); ``decimals`` of ``done`` (1 where it is
    fractional, e.g. runs partly trained); ``clock``: seconds, monotonic (for tests); ``started``:
    when the phase's wait began (``clock``'s time) if before the first update (e.g. a compile before
    the first step), for the elapsed time. The estimate of the time left is (time since the first
    update) × (left / done since then), shown once ``eta_after`` of the total is done since then
    (a batch's first minutes, a compile and the short early episodes, say little of its pace: issue
    46's first estimate was ``about 122:13:16 left``)."""

    def __init__(self, total: float, unit: str, enabled: bool = True, *, desc: str = "", decimals: int = 0,
                 every: float = PLAIN_EVERY_S, stream: IO[str] | None = None,
                 clock: Callable[[], float] = time.monotonic, started: float | None = None, eta_after: float = 0.0):
        self.total, self.unit, self.enabled, self.desc = total, unit, enabled, desc
        self.decimals, self.every, self.clock, self.started, self.eta_after = decimals, every, clock, started, eta_after
        self._stream = stream
        self._bar: Any = None
        self._tty: bool | None = None
        self._first: tuple[float, float] | None = None  # (time, done) at the first update
        self._last_line = -math.inf
        self._pending = False      # an update not yet written as a plain line
        self.done = 0.0
        self.postfix: dict[str, Any] = {}
        self.said: set[str] = set()  # the notes printed

    def update(self, done: float, postfix: Mapping[str, Any] | None = None) -> None:
        """Set the progress to ``done`` (absolute, in ``unit``) and the numbers shown beside it."""
        if not self.enabled:
            return
        now = self.clock()
        if self._first is None:
            self._first = (now, float(done))
        self.done = float(done)
        if postfix is not None:
            self.postfix = dict(postfix)
        if self.tty:
            self._update_bar()
        else:
            self._pending = True
            if now - self._last_line >= self.every:
                self._write_line(now)

    def close(self) -> None:
        """End the phase: the bar stays on screen; a last plain line if there was news since."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self._pending and self._tty is False:
            self._write_line(self.clock())

    def __enter__(self) -> ProgressDisplay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def stream(self) -> IO[str]:
        return self._stream if self._stream is not None else sys.stderr

    @property
    def tty(self) -> bool:
        """Whether the stream is a terminal with a size (decided once, at the first update): some
        ``docker exec -t`` and CI terminals report 0 x 0, where a bar draws nothing, and get the plain
        lines; one that cannot be asked its size counts as having one."""
        if self._tty is None:
            try:
                self._tty = bool(self.stream.isatty())
            except (AttributeError, ValueError):  # no isatty, or a closed stream
                self._tty = False
            with contextlib.suppress(AttributeError, OSError, ValueError):
                self._tty = self._tty and os.get_terminal_size(self.stream.fileno()).columns > 0
        return self._tty

    def eta_s(self, now: float | None = None) -> float:
        """Seconds left at the pace since the first update (NaN before any progress)."""
        if self._first is None:
            return math.nan
        now = self.clock() if now is None else now
        t0, d0 = self._first
        moved, left = self.done - d0, max(self.total - self.done, 0.0)
        if left == 0:
            return 0.0
        if moved <= 0 or now <= t0 or moved < self.eta_after * self.total:
            return math.nan
        return (now - t0) * left / moved

    def note(self, text: str) -> None:
        """Print ``text`` on its own line (above a bar, which stays), once (every worker of a
        population says its compile), where ``enabled``."""
        if not self.enabled or text in self.said:
            return
        self.said.add(text)
        if self._bar is not None:
            self._bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def line(self, now: float | None = None) -> str:
        """The plain progress line, e.g. ``train: 12,000/120,000 steps (10%), 0:21 elapsed, about
        3:09 left | ep 52 mean100 -180.3``."""
        now = self.clock() if now is None else now
        began = self.started if self.started is not None else self._first[0] if self._first is not None else now
        share = f" ({100 * self.done / self.total:.0f}%)" if self.total else ""
        head = f"{self.desc}: " if self.desc else ""
        total = f"{self.total:,.0f}" if float(self.total).is_integer() else self._count(self.total)
        text = (f"{head}{self._count(self.done)}/{total} {self._units()}{share}, "
                f"{format_duration(now - began)} elapsed, about {format_duration(self.eta_s(now))} left")
        post = format_postfix(self.postfix)
        return f"{text} | {post}" if post else text

    def _units(self) -> str:
        return self.unit if self.total == 1 else f"{self.unit}s"

    def _count(self, x: float) -> str:
        return f"{x:,.{self.decimals}f}"

    def _write_line(self, now: float) -> None:
        self._last_line = now
        self._pending = False
        print(self.line(now), file=self.stream, flush=True)

    def _update_bar(self) -> None:
        if self._bar is None:
            from tqdm import tqdm

            head = "{desc}: " if self.desc else ""
            self._bar = tqdm(total=self.total, initial=self.done, unit=self.unit, desc=self.desc or None,
                             file=self.stream, dynamic_ncols=True, smoothing=0.1,
                             bar_format=f"{head}{{percentage:3.0f}}%|{{bar}}| {{n:,.{self.decimals}f}}/{{total:,.0f}} "
                                        f"{self._units()} [{{elapsed}}<{{remaining}}{{postfix}}]")
            if self.started is not None:  # tqdm's elapsed counts from its start_t (its own clock)
                self._bar.start_t -= self.clock() - self.started
        self._bar.set_postfix_str(format_postfix(self.postfix), refresh=False)
        self._bar.update(self.done - self._bar.n)  # a step back too; tqdm refreshes at most every 0.1 s


def training_postfix(p: Progress) -> dict[str, Any]:
    """The numbers beside a training's bar: episodes (or steps), the training mean named by the
    episodes it covers (``mean26`` before an agent's 100th), ε, the rate and the agents solved."""
    postfix: dict[str, Any] = {"ep": p.episodes} if p.unit == "step" else {"steps": p.env_steps}
    if p.mean_reward == p.mean_reward:  # no NaN before the first episode ends
        postfix[f"mean{min(MEAN_WINDOW, max(1, p.episodes // max(p.agents, 1)))}"] = round(p.mean_reward, 1)
    postfix.update({"eps": round(p.epsilon, 3), "steps/s": round(p.steps_per_s)})
    if p.solved:
        postfix["solved"] = f"{p.solved}/{p.agents}"
    return postfix


class TrainingProgress:
    """A callback for ``train(..., progress=)`` / ``resume``: a bar over the budget while training,
    then one over the final test's episodes (``Progress.phase == "test"``); nothing unless
    ``enabled``. ``stream``, ``every``, ``clock``: as for :class:`ProgressDisplay`."""

    def __init__(self, enabled: bool = True, *, stream: IO[str] | None = None, every: float = PLAIN_EVERY_S,
                 clock: Callable[[], float] = time.monotonic):
        self.enabled, self.stream, self.every, self.clock = enabled, stream, every, clock
        self.display: ProgressDisplay | None = None
        self.phase: str | None = None
        self.started = clock()  # the training bar's elapsed counts from here (a compile comes first)
        self.said: list[str] = []

    def say(self, note: str) -> None:
        """Print ``note`` on its own line, once (the same note again prints nothing), where a wait
        begins that no bar covers: the start before the first step, the compile, the writing of
        the run's files after its test."""
        if not self.enabled or not note or note in self.said:
            return
        self.said.append(note)
        if self.display is not None and self.display.tty:
            self.display.close()  # the note below the bar, not through it
        print(note, file=self.stream if self.stream is not None else sys.stderr, flush=True)

    def __call__(self, p: Progress) -> None:
        """Show one :class:`Progress`."""
        if not self.enabled or (p.phase == "test" and WRITING_NOTE in self.said):  # a worker's late test record
            return
        if p.phase == "compile":  # a wait before the first step: say what it is, once
            self.say(p.note)
            return
        test = p.phase == "test"
        total, done = (p.test_total, p.test_done) if test else (p.total_units, p.done_units)
        if p.phase != self.phase:
            self.close()
            first, self.phase = self.phase is None, p.phase
            self.display = ProgressDisplay(max(total, 1), "episode" if test else p.unit, desc=p.phase,
                                           every=self.every, stream=self.stream, clock=self.clock,
                                           started=self.started if first and not test else None)
        assert self.display is not None
        self.display.update(done, {} if test else training_postfix(p))
        if test and done >= total > 0:  # the test is over: the run's files come next (seconds)
            self.close()
            self.say(WRITING_NOTE)

    def close(self) -> None:
        if self.display is not None:
            self.display.close()
            self.display = None

    def __enter__(self) -> TrainingProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
