"""A tuning directory's files and its study's storage: where ``tune run`` writes and ``tune report`` reads.

Layout of a tuning directory::

    DIR/tune.yaml        the spec, --seeds, --set, the study's name and storage (written once)
    DIR/study.db         the Optuna study (SQLite), unless --storage names another database
    DIR/best.yaml        the best trial's config, for `lunar-dqn train --config DIR/best.yaml`
    DIR/tmp/             populations in training (each resumed from its checkpoint by a rerun)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lunar_dqn.apps.tune.spec import TuneSpec, parse_tune_spec
from lunar_dqn.errors import LunarDQNError, RunDirError
from lunar_dqn.io import rundir

META = "tune.yaml"
DATABASE = "study.db"
BEST = "best.yaml"
TMP = "tmp"
SQLITE_TIMEOUT_S = 60  # workers of one study write to one SQLite file: wait for its lock this long


def import_optuna() -> Any:
    try:
        import optuna
    except ImportError:
        raise LunarDQNError("tuning needs Optuna, which is not installed: pip install 'lunar-dqn[tune]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # the library does not print; Optuna logs at INFO
    return optuna


def default_storage(out: Path) -> str:
    return f"sqlite:///{(out / DATABASE).resolve()}"


def open_storage(url: str) -> Any:
    """Optuna's RDB storage at a SQLAlchemy ``url`` (SQLite waits for its lock when workers write)."""
    optuna = import_optuna()
    kwargs = {"connect_args": {"timeout": SQLITE_TIMEOUT_S}} if url.startswith("sqlite") else {}
    try:
        return optuna.storages.RDBStorage(url, engine_kwargs=kwargs)
    except Exception as exc:  # noqa: BLE001  (SQLAlchemy: bad URL, missing driver, unreachable server)
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise LunarDQNError(f"cannot open the study storage {url}: {first}; give a SQLAlchemy URL such as "
                            "sqlite:///study.db or postgresql://user@host/db") from None


def read_meta(out: Path) -> dict[str, Any]:
    """DIR/tune.yaml, or a one-line error if DIR is no tuning directory."""
    path = out / META
    if not path.is_file():
        raise RunDirError(f"{out} is not a tuning directory (no {META}); give the --out of a `lunar-dqn tune run`")
    return rundir.read_mapping(path, "spec", f"{path} is corrupt; use a new --out")


def spec_of(meta: dict[str, Any]) -> TuneSpec:
    """The spec recorded in DIR/tune.yaml."""
    return parse_tune_spec(meta["spec"], str(meta.get("study") or "tune"))
