"""The command line. ``epid.cli.app`` holds the Typer app; :func:`main` is the entry point.

Nothing is imported here at import time: the console script imports this package first,
and :func:`main` imports the app inside its ``try``, so a Ctrl-C while the app is still
loading ends quietly (``epid: interrupted``, exit code 130) instead of with a traceback.
(The few milliseconds before this package is imported belong to the interpreter's own
start-up and the console-script wrapper, which no package can guard.)
"""

__all__ = ["app", "main"]


def main():  # noqa: ANN201 (no typing import here: see the module docstring)
    """Entry point of the ``epid`` console script and of ``python -m epid``."""
    import sys

    try:
        from epid.cli.app import app

        app(prog_name="epid")
    except KeyboardInterrupt:
        sys.stderr.write("epid: interrupted\n")
        sys.exit(130)


def __getattr__(name):  # noqa: ANN001, ANN202 (``from epid.cli import app``, on first use)
    if name == "app":
        from epid.cli.app import app

        return app
    raise AttributeError(f"module 'epid.cli' has no attribute {name!r}")
