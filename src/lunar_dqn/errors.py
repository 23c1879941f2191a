"""The one exception type a user sees: its message says what is wrong and how to fix it."""


class LunarDQNError(Exception):
    """Bad input (config, CLI value, env, file). The CLI prints it on one line and exits 2."""


class ConfigError(LunarDQNError):
    """A config value, key, preset or config file is invalid."""


class ModelFileError(LunarDQNError):
    """A model or checkpoint file is missing, truncated, corrupt or of another kind."""


class RunDirError(LunarDQNError):
    """A run directory cannot be used (holds another run, holds no run, not writable)."""
