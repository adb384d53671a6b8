"""ISO date-times with a UTC offset as the time column (issue 23, the fault campaign).

The finding: a time column such as ``2026-03-29T01:59:59.5+01:00`` was "not a number"
(the date-time pattern had no offset). Now an offset (Z, +01:00, -0500) is read, the times
are taken in UTC, and the seconds between them are what counts, across a change of
summer time too.
"""

from __future__ import annotations

from numpy.testing import assert_allclose

from epid.logs import read_log


def test_times_with_utc_offsets_across_a_summer_time_change(tmp_path):
    p = tmp_path / "dst.csv"
    p.write_text(
        "time,u_p[V],p[MPa]\n"
        "2026-03-29T01:59:59.5+01:00,1.0,0.1\n"  # 00:59:59.5 UTC
        "2026-03-29T03:00:00.0+02:00,1.1,0.2\n"  # 01:00:00.0 UTC: 0.5 s later
        "2026-03-29T01:00:00.5Z,1.2,0.3\n"  # 1.0 s after the first
        "2026-03-29T02:00:01-0100,1.3,0.4\n"  # 03:00:01 UTC
    )
    log = read_log(p, ("t", "u_p", "p"), min_rows=3)
    # hand: the UTC times 00:59:59.5, 01:00:00.0, 01:00:00.5, 03:00:01.0
    assert_allclose(log.t, [0.0, 0.5, 1.0, 7201.5], rtol=0, atol=1e-9)


def test_times_without_an_offset_read_as_before(tmp_path):
    p = tmp_path / "naive.csv"
    p.write_text("time,u_p[V],p[MPa]\n2026-03-29T01:59:59.5,1,0.1\n2026-03-29T03:00:00,1.1,0.2\n"
                 "2026-03-29T03:00:00.5,1.2,0.3\n")  # fmt: skip
    log = read_log(p, ("t", "u_p", "p"), min_rows=3)
    assert_allclose(log.t, [0.0, 3600.5, 3601.0], rtol=0, atol=1e-9)
