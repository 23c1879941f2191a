"""What ``record`` and ``watch`` check before anything heavy loads: the video file's name and
folder, and whether a window can open. Imports neither torch nor gymnasium, so these refusals
come at once (issue 46)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from lunar_dqn.errors import LunarDQNError

FORMATS = (".gif", ".mp4")


def check_output(path: str | Path, overwrite: bool = False) -> Path:
    """The output path, or a clear error when its format is unknown, its folder unwritable, or it
    exists already (unless ``overwrite``)."""
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise LunarDQNError(f"cannot write {path.name}: unknown video format {path.suffix or '(none)'!r}; "
                            "use a .gif or .mp4 file name")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise LunarDQNError(f"cannot write {path}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise LunarDQNError(f"cannot write {path}: folder {folder} is not writable")
    if path.exists() and not overwrite:
        raise LunarDQNError(f"{path} exists already; choose another --out, or add --force to overwrite it")
    return path


def has_display() -> bool:
    """Whether a window can open (an X11 or Wayland display on Linux; assumed elsewhere)."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def require_display(instead: str = "lunar_dqn.io.render.record(policy, 'landing.gif')") -> None:
    """Raise a one-line error pointing at ``instead`` (how to write a video of the same policy)
    where no window can open."""
    if not has_display():
        raise LunarDQNError(f"no display found (DISPLAY is not set), so no window can open; "
                            f"write a video instead: {instead}")
