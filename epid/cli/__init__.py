"""The command line. ``epid.cli.app`` holds the Typer app; :func:`main` is the entry point."""

from epid.cli.app import app


def main() -> None:
    """Entry point of the ``epid`` console script and of ``python -m epid``."""
    app(prog_name="epid")


__all__ = ["app", "main"]
