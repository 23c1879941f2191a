"""The tally of a batch of jobs' progress: the experiment runner's runs, the tuner's trials."""

from __future__ import annotations

import threading
from collections.abc import Callable

from lunar_dqn.training.progress import Progress


class BatchTally:
    """Progress over a batch of jobs (populations of an experiment or a study): the units done
    (runs, trials), fractional while jobs train, and the env steps, from each job's
    :class:`Progress` records (thread-safe: worker records arrive on another thread). ``show`` is
    called with (units done, env steps) after every change; ``done`` units (earlier runs, told
    trials) with their ``env_steps`` count from the start; ``testing``: how many jobs are in their
    final test now (a job that trained to its budget counts as its units until it ends)."""

    def __init__(self, show: Callable[[float, int, int], None], done: float = 0, env_steps: int = 0):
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
