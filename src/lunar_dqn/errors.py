"""The one exception type a user sees: its message says what is wrong and how to fix it."""


class LunarDQNError(Exception):
    """Bad input (config, CLI value, env, file). The CLI prints it on one line and exits 2."""


class ConfigError(LunarDQNError):
    """A config value, key, preset or config file is invalid."""


class ModelFileError(LunarDQNError):
    """A model or checkpoint file is missing, truncated, corrupt or of another kind."""


class RunDirError(LunarDQNError):
    """A run directory cannot be used (holds another run, holds no run, not writable)."""


def one_line_if_uncaught(exc: LunarDQNError) -> LunarDQNError:
    """``exc``, marked to print as one line (``lunar_dqn: error: ...``, exit 1) rather than a
    traceback where the script that called the Python API does not catch it: a mistake of the
    script's shape, such as workers= without a main guard, whose traceback points nowhere useful.
    Caught, it is an ordinary exception; other exceptions keep Python's hook."""
    import sys

    exc.one_line = True  # type: ignore[attr-defined]
    if not getattr(sys.excepthook, "lunar_dqn", False):
        previous = sys.excepthook

        def hook(kind: type[BaseException], value: BaseException, trace: object) -> None:
            if getattr(value, "one_line", False):
                print(f"lunar_dqn: error: {value}", file=sys.stderr)
            else:
                previous(kind, value, trace)  # type: ignore[arg-type]

        hook.lunar_dqn = True  # type: ignore[attr-defined]
        sys.excepthook = hook
    return exc
