"""Progress on the terminal: one display for training, the final test, experiments and tuning.

:class:`Progress` is the one progress record that a training (one process, a worker's share, a
population) reports, :meth:`Progress.combine` sums many workers' into one, and :class:`Throttle`
is the one "about twice a second". :class:`ProgressDisplay` shows ``done / total`` of one phase, as
a tqdm bar on a terminal or, where the stream is not one (``| tee``, a log file, a CI job), as a
plain line every ``every`` seconds, so that a redirected run is not silent for minutes. It never
computes a rate of its own: a caller that wants one passes it in the postfix, so it shows once.
Only front ends (the CLI, the experiment runner) create displays; the library proper never prints,
except :func:`notes_only`, the Python API's default ``progress``, which says a wait's note (a compile).
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import IO, Any

from lunar_dqn.core.stats import MEAN_WINDOW

PLAIN_EVERY_S = 10.0  # seconds between plain lines when the stream is not a terminal
REPORT_EVERY_S = 0.5  # seconds between progress records: "about twice a second"
BATCH_ETA_AFTER = 0.02  # share of an experiment's runs (a study's trials) done before its bar estimates the time left


@dataclass(kw_only=True)
class Progress:
    """What a progress display needs, passed to a ``progress`` callback about twice a second.

    Built by keyword only. Counts are over all the agents the record covers.
    """

    episodes: int = 0            # finished episodes
    env_steps: int = 0           # environment steps
    done_units: int = 0          # progress in the budget's unit (episodes or env steps)
    total_units: int = 0         # the whole budget in that unit
    mean_reward: float = math.nan  # mean over agents of their last-100-episode training mean
    epsilon: float = 0.0         # mean ε over active agents
    steps_per_s: float = 0.0     # environment steps per second since (re)start
    unit: str = "step"           # the budget's unit: "episode" or "step"
    phase: str = "train"         # "compile", "train" or "test"
    test_done: int = 0           # final test: episodes played so far, all tested agents
    test_total: int = 0          # final test: episodes to play, all tested agents (0 while training)
    note: str = ""               # phase "compile": a line for the user before a wait (the library never prints)
    agents: int = 1              # how many agents the record covers (weights the means in combine)
    solved: int = 0              # agents that stop_when_solved stopped, confirmed solved (their budget counts as done)

    @staticmethod
    def combine(parts: Sequence[Progress], *, total_units: int, unit: str, expected: int) -> Progress:
        """One record for many workers from each one's latest (``expected`` of them in all; those
        not heard from count as not started): sums, means weighted by ``agents``, the rate of the
        ones training; ``phase`` is "test" once all ``expected`` are testing."""
        testing = len(parts) == expected and all(p.phase == "test" for p in parts)
        means = [(p.mean_reward, p.agents) for p in parts if p.mean_reward == p.mean_reward]
        training = [p for p in parts if p.phase == "train"]
        return Progress(
            episodes=sum(p.episodes for p in parts), env_steps=sum(p.env_steps for p in parts),
            done_units=sum(p.total_units if p.phase == "test" else p.done_units for p in parts),
            total_units=total_units,
            mean_reward=sum(m * n for m, n in means) / sum(n for _, n in means) if means else math.nan,
            epsilon=sum(p.epsilon * p.agents for p in training) / sum(p.agents for p in training) if training
            else 0.0,
            steps_per_s=sum(p.steps_per_s for p in training), unit=unit, phase="test" if testing else "train",
            test_done=sum(p.test_done for p in parts) if testing else 0,
            test_total=sum(p.test_total for p in parts) if testing else 0,
            agents=sum(p.agents for p in parts), solved=sum(p.solved for p in parts))


ProgressFn = Callable[[Progress], None]


class Throttle:
    """``ready()`` is true at most once every ``every`` seconds (the first call: true); ``force``
    makes it true now (a phase's first and last update)."""

    def __init__(self, every: float = REPORT_EVERY_S, clock: Callable[[], float] = time.monotonic):
        self.every, self.clock = every, clock
        self.last = -math.inf

    def ready(self, force: bool = False) -> bool:
        now = self.clock()
        if force or now - self.last >= self.every:
            self.last = now
            return True
        return False


class RunClock:
    """A run's clock: ``wall_s()`` is the seconds of earlier calls (``offset``: a resume's, the
    compiled step's build) plus this call's since :meth:`start`; ``rate(steps)`` its env steps per
    second since then."""

    def __init__(self, offset: float = 0.0):
        self.offset, self.started, self.steps_at_start = offset, time.monotonic(), 0

    def start(self, steps: int) -> None:
        """Start this call's seconds now, at ``steps`` env steps (the whole population's)."""
        self.started, self.steps_at_start = time.monotonic(), steps

    def wall_s(self) -> float:
        return self.offset + time.monotonic() - self.started

    def rate(self, steps: int) -> float:
        """Env steps per second since :meth:`start`, given the population's ``steps`` now."""
        return (steps - self.steps_at_start) / max(time.monotonic() - self.started, 1e-9)


def notes_only(stream: IO[str] | None = None) -> ProgressFn:
    """A ``progress`` callback that prints only the notes of waits (phase "compile": the compiled
    step's build, 10–60 s) on ``stream`` (default stderr), each once: the Python API's default, so
    that a script's ``train`` is not silent through its compile (issue 46)."""
    said: set[str] = set()

    def show(p: Progress) -> None:
        if p.phase == "compile" and p.note and p.note not in said:
            said.add(p.note)
            print(p.note, file=stream if stream is not None else sys.stderr, flush=True)

    return show


def test_reporter(progress: ProgressFn | None, base: Progress, total: int) -> Callable[[int, int], None] | None:
    """A callback ``(done, total)`` for a test's episodes that reports ``base`` in phase "test"
    with those counts about twice a second (its first and last always); it reports (0, ``total``)
    at once. None without ``progress``."""
    if progress is None:
        return None
    throttle = Throttle()

    def report(done: int, of: int) -> None:
        if throttle.ready(force=done in (0, of)):
            progress(dataclasses.replace(base, phase="test", test_done=done, test_total=of))

    report(0, total)
    return report


def format_duration(seconds: float) -> str:
    """``75`` → ``"1:15"``, ``3725`` → ``"1:02:05"``; ``"?"`` for an unknown duration."""
    if seconds != seconds or seconds in (float("inf"), float("-inf")) or seconds < 0:
        return "?"
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def has_size(stream: IO[str]) -> bool:
    """Whether the terminal behind ``stream`` reports a width (some ``docker exec -t`` and CI
    terminals report 0 x 0, where a bar draws nothing); true where it cannot be asked."""
    try:
        return os.get_terminal_size(stream.fileno()).columns > 0
    except (AttributeError, OSError, ValueError):
        return True


def format_postfix(postfix: Mapping[str, Any] | None) -> str:
    """``{"ep": 52, "mean100": -180.26}`` → ``"ep 52 mean100 -180.3"`` (ints with thousands
    separators, floats to 4 significant digits, anything else as ``str``)."""
    if not postfix:
        return ""
    parts = []
    for key, value in postfix.items():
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
        self.eta_after = eta_after
        self.started = started
        self.decimals, self.every, self.clock = decimals, every, clock
        self._stream = stream
        self._bar: Any = None
        self._tty: bool | None = None
        self._first: tuple[float, float] | None = None  # (time, done) at the first update
        self._last_line = -float("inf")
        self._pending = False      # an update not yet written as a plain line
        self.done = 0.0
        self.postfix: dict[str, Any] = {}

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
        if not self.enabled:
            return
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
        """Whether the stream is a terminal with a size (decided once, at the first update): a
        terminal of size 0 x 0 gets the plain lines."""
        if self._tty is None:
            isatty = getattr(self.stream, "isatty", None)
            try:
                self._tty = bool(isatty()) and has_size(self.stream) if isatty is not None else False
            except ValueError:  # a closed stream
                self._tty = False
        return self._tty

    def eta_s(self, now: float | None = None) -> float:
        """Seconds left at the pace since the first update (NaN before any progress)."""
        if self._first is None:
            return float("nan")
        now = self.clock() if now is None else now
        t0, d0 = self._first
        moved, left = self.done - d0, max(self.total - self.done, 0.0)
        if left == 0:
            return 0.0
        if moved <= 0 or now <= t0 or moved < self.eta_after * self.total:
            return float("nan")
        return (now - t0) * left / moved

    def note(self, text: str) -> None:
        """Print ``text`` on its own line (above a bar, which stays), where ``enabled``."""
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def line(self, now: float | None = None) -> str:
        """The plain progress line, e.g. ``train: 12,000/120,000 steps (10%), 0:21 elapsed, about
        3:09 left | ep 52 mean100 -180.3``."""
        now = self.clock() if now is None else now
        began = self.started if self.started is not None else self._first[0] if self._first is not None else now
        elapsed = now - began
        share = f" ({100 * self.done / self.total:.0f}%)" if self.total else ""
        head = f"{self.desc}: " if self.desc else ""
        total = f"{self.total:,.0f}" if float(self.total).is_integer() else self._count(self.total)
        text = (f"{head}{self._count(self.done)}/{total} {self._units()}{share}, "
                f"{format_duration(elapsed)} elapsed, about {format_duration(self.eta_s(now))} left")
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

            n = f"{{n:,.{self.decimals}f}}/{{total:,.0f}}"
            head = "{desc}: " if self.desc else ""
            self._bar = tqdm(total=self.total, initial=self.done, unit=self.unit, desc=self.desc or None,
                             file=self.stream, dynamic_ncols=True, smoothing=0.1,
                             bar_format=f"{head}{{percentage:3.0f}}%|{{bar}}| {n} {self._units()} "
                                        "[{elapsed}<{remaining}{postfix}]")
            if self.started is not None:  # tqdm's elapsed counts from its start_t (its own clock)
                self._bar.start_t = self._bar._time() - (self.clock() - self.started)
        delta = self.done - self._bar.n
        self._bar.set_postfix_str(format_postfix(self.postfix), refresh=False)
        if delta >= 0:
            self._bar.update(delta)  # tqdm refreshes at most every 0.1 s
        else:
            self._bar.n = self.done
            self._bar.refresh()


class BatchTally:
    """Progress over a batch of jobs (populations of an experiment or a study): the units done
    (runs, trials), fractional while jobs train, and the env steps, from each job's
    :class:`Progress` records (thread-safe: worker records arrive on another thread). ``show`` is
    called with (units done, env steps) after every change; ``done`` units (earlier runs, told
    trials) with their ``env_steps`` count from the start; ``testing``: how many jobs are in their
    final test now (a job that trained to its budget counts as its units until it ends)."""

    def __init__(self, show: Callable[[float, int, int], None], done: float = 0, env_steps: int = 0):
        import threading

        self.show, self.done, self.env_steps = show, float(done), int(env_steps)
        self.sizes: dict[int, int] = {}                 # job -> units it holds
        self.live: dict[int, tuple[float, int]] = {}    # job -> (units' worth trained, env steps)
        self.testing: set[int] = set()                  # jobs in their final test
        self.ended: set[int] = set()
        self.lock = threading.Lock()

    def new_batch(self, sizes: dict[int, int]) -> None:
        """The next batch's jobs and their units (job indices start again)."""
        with self.lock:
            self.sizes, self.live, self.ended, self.testing = dict(sizes), {}, set(), set()

    def training(self, job: int, p: Progress) -> None:
        with self.lock:
            if job in self.ended:  # a late record from a worker
                return
            done = p.total_units if p.phase == "test" else p.done_units
            self.live[job] = (done / max(p.total_units, 1) * self.sizes.get(job, 1), p.env_steps)
            if p.phase == "test":
                self.testing.add(job)
            self._show()

    def finished(self, job: int, env_steps: int, done: float | None = None) -> None:
        """Job ``job`` ended: its units count as done (or ``done`` units in all, where the caller
        counts them itself)."""
        with self.lock:
            self.live.pop(job, None)
            self.testing.discard(job)
            self.ended.add(job)
            self.done = self.done + self.sizes.get(job, 1) if done is None else float(done)
            self.env_steps += env_steps
            self._show()

    def _show(self) -> None:
        self.show(self.done + sum(v[0] for v in self.live.values()),
                  self.env_steps + sum(v[1] for v in self.live.values()), len(self.testing))


WRITING_NOTE = "writing the run's files (model, logs, learning curve)…"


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
        if not self.enabled:
            return
        if p.phase == "compile":  # a wait before the first step: say what it is, once
            self.say(p.note)
            return
        if p.phase == "test" and WRITING_NOTE in self.said:  # a worker's late record of the test's end
            return
        if p.phase == "test":
            total, done, unit = p.test_total, p.test_done, "episode"
            postfix: dict[str, Any] = {}
        else:
            total, done, unit = p.total_units, p.done_units, p.unit
            postfix = {"ep": p.episodes} if p.unit == "step" else {"steps": p.env_steps}
            if p.mean_reward == p.mean_reward:  # no NaN before the first episode ends
                # the training mean covers the last 100 episodes, or as many as an agent has had
                window = min(MEAN_WINDOW, max(1, p.episodes // max(p.agents, 1)))
                postfix[f"mean{window}"] = round(p.mean_reward, 1)
            postfix.update({"eps": round(p.epsilon, 3), "steps/s": round(p.steps_per_s)})
            if p.solved:
                postfix["solved"] = f"{p.solved}/{p.agents}"
        if p.phase != self.phase:
            if self.display is not None:
                self.display.close()
            first = self.phase is None
            self.phase = p.phase
            self.display = ProgressDisplay(max(total, 1), unit, desc=p.phase, every=self.every,
                                           stream=self.stream, clock=self.clock,
                                           started=self.started if first and p.phase == "train" else None)
        assert self.display is not None
        self.display.update(done, postfix)
        if p.phase == "test" and done >= total > 0:  # the test is over: the run's files come next (seconds)
            self.display.close()
            self.say(WRITING_NOTE)

    def close(self) -> None:
        if self.display is not None:
            self.display.close()
            self.display = None

    def __enter__(self) -> TrainingProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
