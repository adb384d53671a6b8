"""Faults of the log reader and of fit-step from issue 14, each reproduced as its user met
it. Every test here failed on the code before the fix (main at e56e547): a hang, a
misleading message, or a message that names no file.

Expected values: the numbers written into the files (hand-made), or the simulator truth
T_p = 0.15 s, K_p = 0.22 MPa/V of tests/test_step.py.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.cli.app import app
from epid.errors import DataError
from epid.logs import read_log

ROOT = Path(__file__).resolve().parents[1]
TABLE = "t,u,p\n" + "".join(f"{i * 0.01:.2f},{1.5 if i < 50 else 2.5},0.2\n" for i in range(100))


def _python(code: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter (a hang fails the test instead of the suite)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True, text=True, timeout=timeout, env=env,
    )  # fmt: skip


def test_fifo_is_read_once(tmp_path):
    # issue 14, 7: a FIFO as the log was opened twice, the second open blocked for ever
    fifo = tmp_path / "log.fifo"
    os.mkfifo(fifo)
    r = _python(
        f"""
        import threading
        from pathlib import Path
        def write():
            with open({str(fifo)!r}, "w") as f:
                f.write({TABLE!r})
        threading.Thread(target=write, daemon=True).start()
        from epid.logs import read_log
        log = read_log(Path({str(fifo)!r}), ["u", "p"])
        print(len(log), log["u"][-1])
        """
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["100", "2.5"]


def test_pipe_is_not_called_empty():
    # issue 14, 9: a pipe (process substitution, /dev/fd/N) gave "the file is empty"
    r = _python(
        f"""
        import os, threading
        from pathlib import Path
        rd, wr = os.pipe()
        def write():
            os.write(wr, {TABLE!r}.encode())
            os.close(wr)
        threading.Thread(target=write, daemon=True).start()
        from epid.logs import read_log
        log = read_log(Path(f"/dev/fd/{{rd}}"), ["u", "p"])
        print(len(log))
        """
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "100"


@pytest.mark.parametrize("extra", [0, 1])
def test_a_stream_beyond_the_size_limit_is_one_line_error(tmp_path, extra):
    # issue 14: "non-regular files are read once, with a size limit" (MAX_STREAM_BYTES,
    # 1 GiB, set to 1 MiB here): a FIFO holding a valid log of limit + 1 bytes is refused
    # by the CLI with one line, exit 1, no traceback; one of exactly the limit is read
    from epid.logs import source

    assert source.MAX_STREAM_BYTES == 1 << 30
    limit = 1 << 20
    rows = [f"{i * 0.01:.2f},{1.5 if i % 200 < 100 else 2.5},0.2" for i in range(80000)]
    text = "t,u,p\n" + "\n".join(rows) + "\n"
    text = text[: text.rindex("\n", 0, limit - 20) + 1]  # whole rows, then a comment
    text += "#" * (limit + extra - len(text) - 1) + "\n"
    assert len(text.encode()) == limit + extra
    full = tmp_path / "log.csv"
    full.write_text(text)
    fifo = tmp_path / "log.fifo"
    os.mkfifo(fifo)
    r = _python(
        f"""
        import shutil, sys, threading
        from pathlib import Path
        def write():
            try:
                with open({str(fifo)!r}, "wb") as f, open({str(full)!r}, "rb") as g:
                    shutil.copyfileobj(g, f)
            except BrokenPipeError:  # the reader stops at the limit + 1 bytes
                pass
        threading.Thread(target=write, daemon=True).start()
        from epid.logs import read_log, source
        source.MAX_STREAM_BYTES = {limit}
        if {extra}:
            from epid.cli import main
            sys.argv = ["epid", "fit-step", {str(fifo)!r}]
            main()
        else:
            print(len(read_log(Path({str(fifo)!r}), ["u", "p"])))
        """
    )
    assert "Traceback" not in r.stderr, r.stderr[-2000:]
    if extra:
        assert r.returncode == 1, r.stderr
        assert r.stderr.splitlines()[-1] == (
            f"epid: error: {fifo}: more than 1 MiB from a pipe or device; write the log to a "
            "file first"
        )
        assert sum(ln.startswith("epid: error:") for ln in r.stderr.splitlines()) == 1
    else:
        assert r.returncode == 0, r.stderr
        assert int(r.stdout) == text.count(",2.5,") + text.count(",1.5,")  # every row


def test_long_comment_preamble(tmp_path):
    # issue 14, 9: more than 256 KB of comments before the table gave "no data, only comments"
    path = tmp_path / "preamble.csv"
    path.write_text("".join(f"# calibration note {i:06d}\n" for i in range(15000)) + TABLE)
    assert path.stat().st_size > 300_000
    log = read_log(path, ["u", "p"])
    assert len(log) == 100 and log["p"][0] == 0.2e6


def test_one_line_longer_than_256_kb(tmp_path):
    # issue 14, 9: a comment line of 300 KB above the table gave "no data, only comments"
    path = tmp_path / "longline.csv"
    path.write_text("# " + "x" * 300_000 + "\n" + TABLE)
    assert len(read_log(path, ["u", "p"])) == 100


def test_utf16_without_bom(tmp_path):
    # issue 14, 9: UTF-16 without a BOM was called "binary data"
    for enc in ("utf-16-le", "utf-16-be"):
        path = tmp_path / f"{enc}.csv"
        path.write_bytes(TABLE.encode(enc))
        log = read_log(path, ["u", "p"])
        assert len(log) == 100 and log["u"][-1] == 2.5


def test_ten_megabyte_data_line_is_one_line_error(tmp_path):
    # issue 14, 1: a log whose data line is 10 MB long looped (hung) without end
    path = tmp_path / "huge.csv"
    path.write_text("t,u,p\n" + "1.0," * 2_500_000 + "1\n" + TABLE[6:])
    r = _python(
        f"""
        from pathlib import Path
        from epid.errors import DataError
        from epid.logs import read_log
        try:
            read_log(Path({str(path)!r}), ["u", "p"])
        except DataError as exc:
            print(exc)
        """,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert (
        r.stdout.strip()
        == f"{path}: line 2 has 2500001 fields where the table has 3; fix or delete that line"
    )


def test_time_near_1e300_names_file_and_column(tmp_path):
    # issue 14, 1: a time column near 1e300 gave a false fit error that named no file
    path = tmp_path / "t300.csv"
    rows = [
        f"{1e300 * (1 + i * 1e-10)!r},{1.5 if i < 50 else 2.5},{0.2 + (i > 50) * 0.1}"
        for i in range(100)
    ]
    path.write_text("t,u,p\n" + "\n".join(rows) + "\n")
    with pytest.raises(
        DataError, match=r"t300.csv: column 't' holds times up to 1e\+300 s.*--time-unit"
    ):
        read_log(path, ["u", "p"])
    res = CliRunner().invoke(app, ["fit-step", str(path)])
    assert res.exit_code == 1 and str(path) in res.output and "Traceback" not in res.output


def test_levels_held_200_s_at_100_hz():
    """issue 14, 5: levels held 200 s at 100 Hz were refused ("the time constant would be
    faster than the sampling", false). Truth: the simulator's 0.15 s and 0.22 MPa/V."""
    from epid.identify.step import fit_step, step_model

    t = np.arange(0, 600, 0.01)
    u = np.where(t < 200, 1.5, np.where(t < 400, 2.5, 2.0))
    p = step_model(t, u, 0.15, 0.22e6, 0.02, 0.08e6)
    p = p + 2e3 * np.random.default_rng(5).standard_normal(t.size)
    r = fit_step(t, u, p)
    assert_allclose([r.T_p, r.K_p], [0.15, 0.22e6], rtol=0.02)


def test_fit_errors_name_the_file(tmp_path):
    # issue 14, 9: "does not respond" and "no first-order response" named no file
    rng = np.random.default_rng(4)
    t = np.arange(2000) / 100.0
    u = np.where(t >= 5, 2.0, 1.0)
    p = 1.0 + 0.004 * rng.standard_normal(t.size)
    path = tmp_path / "flat.csv"
    path.write_text(
        "t,u,u_p\n" + "".join(f"{a:.2f},{b:g},{c:.5f}\n" for a, b, c in zip(t, u, p, strict=True))
    )
    res = CliRunner().invoke(app, ["fit-step", str(path)])
    assert res.exit_code == 1, res.output
    assert res.output.startswith(f"epid: error: {path}: "), res.output
