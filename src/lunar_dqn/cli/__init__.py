"""The ``lunar-dqn`` command line, thin over the Python API: :func:`main` (``python -m lunar_dqn.cli``)."""

from lunar_dqn.cli.commands import build_parser, main

__all__ = ["build_parser", "main"]
