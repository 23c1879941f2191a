"""What a training reports of its progress: one record for training, the final test, experiments and tuning.

:class:`Progress` is the one progress record that a training (one process, a worker's share, a
population) passes to its ``progress`` callback, :meth:`Progress.combine` sums many workers' into
one, :class:`Throttle` is the one "about twice a second", :func:`test_reporter` reports a final
test's episodes and :class:`RunClock` is a run's wall time and rate. The records are shown by
:mod:`lunar_dqn.apps.terminal` (front ends only: the library proper never prints, except
:func:`notes_only`, the Python API's default ``progress``, which says a wait's note: a compile)
and tallied over a batch of jobs by :class:`lunar_dqn.jobs.BatchTally`.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import IO

REPORT_EVERY_S = 0.5  # seconds between progress records: "about twice a second"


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
