"""One way to run many trainings: jobs, the grouping that makes them, the backends that run them.

``train --workers`` (its shares), the experiment runner (its populations of runs) and the tuner
(its populations of trials) all make a :class:`Job` per population (grouped by
:func:`group_by_shape`) and hand them to :func:`submit` (:func:`run_jobs` and the filing of each
result) with a *work* function that trains the
job (:func:`train_job`) and turns its run directory into what the caller keeps, on a
:class:`Backend` (:func:`make_backend`): ``local`` (this process, or spawned worker processes) or
``ray``. A backend carries its own checks, its worker count and whether its jobs share the
caller's disk: a job named by its configs (:func:`resumable_job`) in a folder of that disk resumes
from its last checkpoint after a kill or a Ctrl-C; on Ray, whose nodes need not share a disk,
jobs work in temporary directories and start over. :class:`BatchTally` sums a batch's progress
records into runs (trials) done.
"""

from lunar_dqn.jobs.backends import (
    BACKENDS,
    Backend,
    JobsFailed,
    LocalBackend,
    RayBackend,
    check_spawnable,
    default_workers,
    import_ray,
    make_backend,
    resolve_workers,
    run_jobs,
    stop_if_reimported,
    submit,
)
from lunar_dqn.jobs.job import (
    Job,
    JobRun,
    OnProgress,
    Work,
    discard,
    even_split,
    group_by_shape,
    job_key,
    remove_stale,
    resumable_job,
    shape_key,
    train_job,
)
from lunar_dqn.jobs.tally import BatchTally

__all__ = ["BACKENDS", "Backend", "BatchTally", "Job", "JobRun", "JobsFailed", "LocalBackend", "OnProgress",
           "RayBackend", "Work", "check_spawnable", "default_workers", "discard", "even_split", "group_by_shape",
           "import_ray", "job_key", "make_backend", "remove_stale", "resolve_workers", "resumable_job", "run_jobs",
           "shape_key", "stop_if_reimported", "submit", "train_job"]
