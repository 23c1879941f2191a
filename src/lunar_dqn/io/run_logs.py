"""A training's logs in its run directory: episodes.csv and evaluations.csv (one row per episode
and per periodic evaluation, rewound to a checkpoint's lengths on resume) and the TensorBoard
events (``charts/...`` for one agent, ``agent<k>/...`` in a population)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from lunar_dqn.io import rundir


class RunLogs:
    """The open logs of one population's training of ``k`` agents.

    ``saved``: a checkpoint's counters, whose ``episodes_csv_bytes`` and ``evaluations_csv_bytes``
    rewind the CSVs to what that checkpoint had seen (None: fresh, the files start with their
    header)."""

    def __init__(self, run_dir: Path, k: int, saved: dict[str, Any] | None = None):
        self.run_dir, self.k = run_dir, k
        episodes, evaluations = (None, None) if saved is None else (saved["episodes_csv_bytes"],
                                                                    saved["evaluations_csv_bytes"])
        self.episodes = rundir.CsvLog(run_dir / rundir.EPISODES, rundir.EPISODE_COLUMNS, episodes)
        self.evaluations = rundir.CsvLog(run_dir / rundir.EVALUATIONS, rundir.EVALUATION_COLUMNS, evaluations)
        self.writer: Any = None

    def open_events(self, purge_step: int | None) -> None:
        """Start the TensorBoard writer (a slow import: only once training starts); it drops the
        events at or past ``purge_step`` (a resume's env steps: what the checkpoint had not seen)."""
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(str(self.run_dir), purge_step=purge_step)

    def tag(self, name: str, k: int) -> str:
        return f"charts/{name}" if self.k == 1 else f"agent{k}/{name}"

    def scalar(self, tag: str, value: float, step: int) -> None:
        """One TensorBoard scalar under its full ``tag`` (e.g. ``charts/steps_per_second``)."""
        self.writer.add_scalar(tag, value, step)

    def episode(self, row: list[Any], mean100: float) -> None:
        """One row of episodes.csv (:data:`rundir.EPISODE_COLUMNS`) and its scalars."""
        k, _, step, reward, _, epsilon, loss = row[:7]
        self.episodes.write(row)
        for name, value in (("episodic_return", reward), ("mean_100", mean100), ("epsilon", epsilon),
                            ("td_loss", loss)):
            if not math.isnan(value):
                self.scalar(self.tag(name, k), value, step)

    def evaluation(self, row: list[Any]) -> None:
        """One row of evaluations.csv (:data:`rundir.EVALUATION_COLUMNS`) and its scalar."""
        k, step, _, mean = row[:4]
        self.evaluations.write(row)
        self.scalar(self.tag("eval_mean_reward", k), mean, step)

    def checkpoint(self) -> dict[str, int]:
        """Everything flushed to disk; the CSVs' lengths, for the checkpoint to rewind them to."""
        marks = {"episodes_csv_bytes": self.episodes.flush(), "evaluations_csv_bytes": self.evaluations.flush()}
        if self.writer is not None:
            self.writer.flush()
        return marks

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
        self.episodes.close()
        self.evaluations.close()
