"""Exceptions raised by epid.

The CLI catches :class:`EpidError` only, so a genuine bug still shows its traceback
(in tests and for the developers) while a user's mistake becomes a one-line message.

- :class:`UsageError`: the command was called wrongly (exit code 2).
- :class:`DataError`: the data or the project file is wrong (exit code 1).
- :class:`FitError`: an estimator could not produce a trustworthy result (exit code 1).
"""


class EpidError(Exception):
    """Base class of every error epid reports to the user."""

    exit_code = 1


class UsageError(EpidError, ValueError):
    """Wrong arguments or options (exit code 2)."""

    exit_code = 2


class DataError(EpidError, ValueError):
    """Bad input data or project file: the message names the file, column or key."""

    exit_code = 1


class FitError(EpidError, RuntimeError):
    """An estimator failed or its result cannot be trusted."""

    exit_code = 1


class EpidWarning(UserWarning):
    """A result was produced but the user should look at something (printed on stderr)."""
