"""Reading measurement logs: the only package that knows CSV dialects and column names.

A log is a text table of samples, one row per sample time. :func:`read_log` finds the
columns a command needs by *role* (``t``, ``u``, ``p``, ``p_A``, ``x``, ...), converts them
to SI units and validates them; :func:`read_table` gives the sniffed raw table.

Modules: :mod:`.roles` (the role mapping and units, public), :mod:`.source` (the file,
read once), :mod:`.dialect` (the pure sniffer), :mod:`.table` (the parse: numpy for plain
numeric tables, else the one pandas call), :mod:`.read` (:func:`read_log`).

Dialects (:mod:`.dialect`): tab, semicolon, comma or whitespace separators; decimal comma;
a header row or none (then columns are named ``"0"``, ``"1"``, ... and given by 0-based
index); a units row under the header; ``#``/``%`` comments and blank lines anywhere; a UTF-8
BOM, UTF-16 with or without a BOM, Latin-1; ISO date-times as the time column
(``2021-03-04 12:00:01``, read as seconds since the first one).

Column names are matched case-insensitively on their *base name*; a unit may follow in
brackets or parentheses (``t [ms]``, ``p (bar)``), after a slash (``p/bar``) or after an
underscore (``time_ms``, ``p_bar``, ``x_mm``). A pressure column given in V is a transducer
voltage and becomes Pa through the transducer line ``p = gain * u_p + offset`` (Eq. 9); a
position in V is a potentiometer voltage, ``x = u / K_m``. ``raw`` leaves the numbers as
they are.

Validation raises :class:`epid.errors.DataError` with one line that names the file and
the column or the 1-based line of the file. Up to 3 missing values in a row are filled
by linear interpolation (inside the log) or cut (at its ends), with an
:class:`epid.errors.EpidWarning`. Uneven sampling and gaps are not errors.
"""

from epid.logs.read import MAX_GAP_FILL, Log, convert, read_log, read_table
from epid.logs.roles import ROLES, UNITS, Role, canonical_unit

__all__ = [
    "Log",
    "read_log",
    "read_table",
    "convert",
    "ROLES",
    "UNITS",
    "Role",
    "canonical_unit",
    "MAX_GAP_FILL",
]
