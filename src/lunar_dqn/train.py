"""The entry points: :func:`train` a population (in this process, or split over worker processes
by :mod:`lunar_dqn.jobs.shares`) and :func:`resume` an interrupted run. The loop itself is
:class:`lunar_dqn.trainer.Trainer`.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime
from pathlib import Path

from lunar_dqn import jobs, rundir
from lunar_dqn.config import Config, check_population
from lunar_dqn.errors import ConfigError
from lunar_dqn.jobs import shares
from lunar_dqn.progress import ProgressFn, notes_only
from lunar_dqn.scoring import EvaluationFn
from lunar_dqn.trainer import Trainer, TrainResult

__all__ = ["TrainResult", "default_run_dir", "resume", "train"]


def default_run_dir(preset: str | None) -> Path:
    """``runs/<preset>-<date>-<time>``."""
    return Path("runs") / f"{preset or 'custom'}-{datetime.now().strftime('%Y%m%d-%H%M%S')}"


NOTES = "notes"  # progress=NOTES: print only the notes of waits (a compile) on stderr, the API's default


def _progress(progress: ProgressFn | str | None) -> ProgressFn | None:
    if progress == NOTES:
        return notes_only()
    if isinstance(progress, str):
        raise ConfigError(f"progress={progress!r} is invalid: give a callable, None (silent) or {NOTES!r}")
    return progress


def train(config: Config | Sequence[Config], out: str | Path | None = None, *, seeds: int | None = None,
          progress: ProgressFn | str | None = NOTES, on_evaluation: EvaluationFn | None = None,
          workers: int | None = None) -> TrainResult:
    """Train one agent, or a population, and test it the paper's way.

    Args:
        config: one config, or one per agent (they must share shapes, see
            :data:`lunar_dqn.config.SHARED_FIELDS`).
        out: the run directory to create (must be new or empty); default ``runs/custom-<time>``.
        seeds: with one config, train this many agents with seeds ``seed, seed+1, ...``.
        progress: called with a :class:`Progress` about twice a second; default ``"notes"``:
            only a wait's note (the compiled step's build, 10–60 s) on stderr; None: silent.
        on_evaluation: called after each periodic evaluation; returns the agents to stop
            (see :data:`EvaluationFn`). With it, training runs in this process.
        workers: processes to split the agents over (never more than the agents), see
            :mod:`lunar_dqn.jobs.shares`; default: this process only, so that a script needs no
            ``if __name__ == "__main__":`` guard (worker processes re-import the calling script).
            The files are the same either way. The CLI's ``train --seeds N`` uses all cores.

    Returns:
        A :class:`TrainResult`; the run directory holds config.yaml, episodes.csv,
        evaluations.csv, test.json, model.safetensors, checkpoint/, TensorBoard events and
        learning_curve.png.
    """
    jobs.stop_if_reimported()
    progress = _progress(progress)
    if isinstance(config, Config):
        agents = 1 if seeds is None else seeds
        if agents < 1:
            raise ConfigError(f"--seeds {agents} is invalid: expected at least 1")
        configs = [config if i == 0 else config.replace(seed=config.seed + i) for i in range(agents)]
    else:
        configs = list(config)
    check_population(configs)
    count = jobs.resolve_workers(1 if workers is None else workers, len(configs))
    run_dir = Path(out) if out is not None else default_run_dir(None)
    if count > 1 and configs[0].ship_first_solved:
        raise ConfigError("ship_first_solved (--until-first-solved) ends the whole population at its first solve, "
                          "so it trains in one process: use workers=1 (--workers 1)")
    if count > 1 and on_evaluation is None:  # the hook is called in this process
        return shares.train_sharded(configs, run_dir, count, progress)
    with rundir.claimed(run_dir, fresh=True):
        return Trainer(configs, run_dir, fresh=True, on_evaluation=on_evaluation, progress=progress).run(progress)


def resume(run_dir: str | Path, progress: ProgressFn | str | None = NOTES) -> TrainResult:
    """Continue an interrupted run from its last checkpoint, exactly as if never stopped
    (``progress`` as for :func:`train`)."""
    progress = _progress(progress)
    run_dir = Path(run_dir)
    if shares.is_sharded(run_dir):
        return shares.resume_sharded(run_dir, progress)
    configs = rundir.load_configs(run_dir)
    with rundir.claimed(run_dir, fresh=False):
        return Trainer(configs, run_dir, fresh=False, progress=progress).run(progress)
