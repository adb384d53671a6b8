"""The command line. ``epid.cli.app`` holds the Typer app; :func:`main` is the entry point.

Nothing is imported here at import time: the console script imports this package first,
and :func:`main` imports the app inside its ``try``, so a Ctrl-C while the interpreter is
still loading the app ends quietly (exit code 130) instead of with a traceback.
"""

from __future__ import annotations

from typing import Any

__all__ = ["app", "main"]


def main() -> None:
    """Entry point of the ``epid`` console script and of ``python -m epid``."""
    import sys

    try:
        from epid.cli.app import app

        app(prog_name="epid")
    except KeyboardInterrupt:
        sys.stderr.write("epid: interrupted\n")
        sys.exit(130)


def __getattr__(name: str) -> Any:  # ``from epid.cli import app``, loaded on first use
    if name == "app":
        from epid.cli.app import app

        return app
    raise AttributeError(f"module 'epid.cli' has no attribute {name!r}")
