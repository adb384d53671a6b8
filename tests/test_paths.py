"""Paths epid reads and writes (issue 23, the fault campaign: paths, writes, signals).

Every path is a regular file or a missing one, checked before any work (epid/paths.py):
a device, a FIFO, a socket or a name over 255 bytes is one line and exit 2. Outputs are
written to a temporary file and renamed (a symlink is replaced, never followed; a full
disk leaves nothing half written). Each test reproduces a finding of the campaign.
"""

from __future__ import annotations

import errno
import os
import socket
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from epid.cli.app import app
from epid.errors import UsageError
from epid.projectfile import read_project_text

runner = CliRunner()
ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
LONG = "a" * 300  # one component over NAME_MAX (255 bytes)


def chardev(path: Path) -> Path:
    """A character device (1, 3: what /dev/null is) at ``path``, or a skip naming why."""
    try:
        os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    except PermissionError:
        pytest.skip("mknod of a character device is not permitted here (needs CAP_MKNOD)")
    return path


def fifo(path: Path) -> Path:
    try:
        os.mknod(path, 0o644 | stat.S_IFIFO)
    except PermissionError:
        pytest.skip("mknod of a FIFO is not permitted here")
    return path


@pytest.fixture
def sock(tmp_path):
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    path = tmp_path / "s.sock"
    try:
        s.bind(str(path))
    except OSError as exc:
        pytest.skip(f"cannot bind a unix socket in {tmp_path} ({exc})")
    yield path
    s.close()


def one_line_exit_2(r) -> str:
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("epid: error: "), r.output
    assert "Traceback" not in r.output
    return lines[0]


def test_a_device_as_the_project_is_refused_and_left_a_device(tmp_path, monkeypatch):
    # the finding: EPID_PROJECT=/dev/null ... --save said "saved ... to /dev/null", exit 0,
    # and replaced the device node with a regular file (null.bak, null.lock beside it)
    dev = chardev(tmp_path / "null")
    monkeypatch.chdir(tmp_path)
    for args, env in (
        (["--project", str(dev)], {}),
        ([], {"EPID_PROJECT": str(dev)}),
    ):
        r = runner.invoke(app, ["calibrate", str(DATA / "calibration.csv"), *args, "--save"],
                          env=env)  # fmt: skip
        line = one_line_exit_2(r)
        assert "character device" in line and str(dev) in line
        assert stat.S_ISCHR(os.lstat(dev).st_mode)
        assert sorted(p.name for p in tmp_path.iterdir()) == ["null"]


def test_reading_a_device_as_a_project_is_refused_before_reading(tmp_path):
    # the finding: a character device (/dev/zero) as the project was read until MemoryError
    dev = chardev(tmp_path / "zero")
    with pytest.raises(UsageError, match="not a regular file"):
        read_project_text(dev)


def test_a_fifo_as_the_project_is_refused_without_blocking(tmp_path):
    # the finding: a FIFO given as --project blocked for ever (open waits for a writer)
    pipe = fifo(tmp_path / "p.toml")
    r = subprocess.run(
        [sys.executable, "-m", "epid", "params", "--project", str(pipe)],
        cwd=ROOT, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert "FIFO" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_a_socket_as_project_or_output_is_refused(sock, tmp_path):
    r = runner.invoke(app, ["params", "--project", str(sock)])
    assert "socket" in one_line_exit_2(r)
    r = runner.invoke(app, ["simulate", "step", "--out", str(sock), "--force"])
    assert "socket" in one_line_exit_2(r)
    assert stat.S_ISSOCK(os.lstat(sock).st_mode)


@pytest.mark.parametrize("option", ["--out", "--plot"])
def test_a_device_or_fifo_as_an_output_is_refused_even_with_force(tmp_path, option):
    for node in (chardev(tmp_path / "dev"), fifo(tmp_path / "fifo")):
        other = str(tmp_path / ("s.csv" if option == "--plot" else "s.png"))
        args = {"--out": str(node), "--plot": other} if option == "--out" else {
            "--out": other, "--plot": str(node)}  # fmt: skip
        r = runner.invoke(app, ["simulate", "square", *sum(args.items(), ()), "--force"])
        assert "not a regular file" in one_line_exit_2(r)
        assert not stat.S_ISREG(os.lstat(node).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dev", "fifo"]


@pytest.mark.parametrize(
    "args",
    [
        ["params", "--project", "{t}/" + LONG],
        ["params", "--init", "--project", "{t}/" + LONG],
        ["simulate", "step", "--out", "{t}/" + LONG],
        ["calibrate", str(DATA / "calibration.csv"), "--plot", "{t}/" + LONG + ".png"],
        ["export-c", "--out", "{t}/" + LONG],
    ],
    ids=["project", "init", "out", "plot", "export-out"],
)
def test_a_name_over_255_bytes_is_one_line_not_a_traceback(tmp_path, args):
    # the finding: an over-long name gave an OSError traceback (File name too long)
    r = runner.invoke(app, [a.replace("{t}", str(tmp_path)) for a in args])
    assert "at most 255" in one_line_exit_2(r)


def test_export_force_replaces_a_symlink_in_the_folder_and_leaves_its_target(tmp_path):
    # the finding: export-c --force followed a symlink in the export folder and overwrote
    # the file outside it
    out, outside = tmp_path / "c", tmp_path / "outside.c"
    out.mkdir()
    outside.write_text("mine\n")
    (out / "epid_ctrl.c").symlink_to(outside)
    r = runner.invoke(app, ["export-c", "--out", str(out), "--force"])
    assert r.exit_code == 0, r.output
    assert outside.read_text() == "mine\n"
    link = out / "epid_ctrl.c"
    assert not link.is_symlink() and "epid_ctrl_step" in link.read_text()


def test_an_output_on_a_dangling_symlink_needs_force_and_replaces_the_link(tmp_path):
    # the finding: --out on a dangling symlink was a traceback
    link, nowhere = tmp_path / "log.csv", tmp_path / "elsewhere" / "x.csv"
    link.symlink_to(nowhere)
    r = runner.invoke(app, ["simulate", "step", "--out", str(link)])
    assert "symbolic link" in one_line_exit_2(r)
    r = runner.invoke(app, ["simulate", "step", "--out", str(link), "--force"])
    assert r.exit_code == 0, r.output
    assert not link.is_symlink() and link.read_text().startswith("t")
    assert not nowhere.parent.exists()


def test_an_export_folder_that_is_a_dangling_symlink_is_one_line(tmp_path):
    out = tmp_path / "c"
    out.symlink_to(tmp_path / "nowhere")
    r = runner.invoke(app, ["export-c", "--out", str(out)])
    assert "broken symbolic link" in one_line_exit_2(r)


def test_no_temporary_file_is_left_beside_an_output(tmp_path):
    out = tmp_path / "s.csv"
    r = runner.invoke(app, ["simulate", "square", "--out", str(out),
                            "--plot", str(tmp_path / "s.png")])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.csv", "s.png"]


def test_a_project_with_a_byte_order_mark_and_crlf_is_read_and_kept_so(tmp_path):
    # the findings: a UTF-8 BOM was "Invalid statement"; a save turned CRLF into LF
    p = tmp_path / "epid.toml"
    p.write_bytes(b"\xef\xbb\xbf# mine\r\n[plant]\r\nA = 4.909e-4\r\n")
    r = runner.invoke(app, ["calibrate", str(DATA / "calibration.csv"), "--project", str(p),
                            "--save"])  # fmt: skip
    assert r.exit_code == 0, r.output
    raw = p.read_bytes()
    assert raw.startswith(b"\xef\xbb\xbf# mine\r\n[plant]\r\nA = 4.909e-4\r\n")
    assert b"[transducer]" in raw and raw.count(b"\n") == raw.count(b"\r\n")
    assert read_project_text(p).startswith("# mine\n")


# ----------------------------------------------------------------- writes that fail


@pytest.fixture
def full_disk(tmp_path):
    """A 64 kB tmpfs at ``tmp_path / "disk"`` (or a skip naming why it cannot be had)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)],
                       capture_output=True, text=True)  # fmt: skip
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs to fill ({r.stderr.strip() or 'not root'})")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def fill(disk: Path, leave: int = 0) -> None:
    """Fill ``disk`` but ``leave`` bytes (in whole pages)."""
    st = os.statvfs(disk)
    free = st.f_bavail * st.f_frsize - leave
    if free > 0:
        (disk / "filler").write_bytes(b"\0" * free)


def one_line_exit_1(r) -> str:
    assert r.exit_code == 1, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("epid: error: "), r.output
    return lines[0]


def test_simulate_out_on_a_full_disk_leaves_the_old_log_and_no_half_file(full_disk):
    # the finding: simulate --out on a full disk left a truncated CSV
    out = full_disk / "s.csv"
    out.write_text("old\n")
    fill(full_disk)
    r = runner.invoke(app, ["simulate", "step", "--out", str(out), "--force"])
    assert "No space left on device" in one_line_exit_1(r)
    assert out.read_text() == "old\n"
    assert sorted(p.name for p in full_disk.iterdir()) == ["filler", "s.csv"]


def test_a_plot_on_a_full_disk_is_one_line_and_no_file(full_disk):
    fill(full_disk, leave=8192)
    plot = full_disk / "cal.png"
    r = runner.invoke(app, ["calibrate", str(DATA / "calibration.csv"), "--plot", str(plot)])
    assert "cannot write the figure" in one_line_exit_1(r)
    assert sorted(p.name for p in full_disk.iterdir()) == ["filler"]


def test_export_on_a_full_disk_leaves_whole_files_or_none(full_disk, tmp_path):
    # the finding: export-c on a full disk left a truncated epid_ctrl.c
    ref = tmp_path / "ref"
    assert runner.invoke(app, ["export-c", "--out", str(ref)]).exit_code == 0
    whole = {p.name: p.read_bytes() for p in ref.iterdir()}
    fill(full_disk, leave=16384)
    out = full_disk / "c"
    r = runner.invoke(app, ["export-c", "--out", str(out)])
    assert "No space left on device" in one_line_exit_1(r)
    for p in out.iterdir():  # every file there is whole; no temporary file is left
        assert p.name in whole and p.read_bytes() == whole[p.name], p.name
    assert len(list(out.iterdir())) < len(whole)


@pytest.mark.parametrize("json_out", [False, True], ids=["table", "json"])
def test_a_full_stdout_is_one_line_and_a_non_zero_exit(json_out):
    # the finding: epid ... > /dev/full was a traceback (and exit 0 for some commands)
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full on this system")
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "epid", "params", *(["--json"] * json_out)],
                           cwd=ROOT, stdout=full, stderr=subprocess.PIPE, text=True,
                           timeout=60)  # fmt: skip
    assert r.returncode == 1, r.stderr
    lines = r.stderr.strip().splitlines()
    assert lines == ["epid: error: cannot write to stdout (No space left on device); "
                     "the output is lost"], r.stderr  # fmt: skip


def test_a_closed_stdout_is_refused_before_any_work(tmp_path):
    # the finding: with stdout closed, --json's output was lost (a traceback, exit 1),
    # after the work was done
    out = tmp_path / "s.csv"
    r = subprocess.run(
        ["sh", "-c", f'exec "$0" -m epid simulate step --json --out {out} >&-', sys.executable],
        cwd=ROOT, stderr=subprocess.PIPE, text=True, timeout=60,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [
        "epid: error: stdout is closed; redirect it to /dev/null to discard the output"
    ]
    assert not out.exists()


def test_a_ceiling_outside_the_working_folder_does_not_turn_the_search_off(tmp_path):
    # the finding: EPID_PROJECT_CEILING naming a folder elsewhere stopped the parent search
    # at once (git ignores such a ceiling)
    from epid.projectfile import find_project

    (tmp_path / "epid.toml").write_text("")
    deep, elsewhere = tmp_path / "x" / "y", tmp_path / "other"
    deep.mkdir(parents=True)
    elsewhere.mkdir()
    env = {"EPID_PROJECT_CEILING": str(elsewhere)}
    assert find_project(None, cwd=deep, environ=env).path == tmp_path / "epid.toml"
    env = {"EPID_PROJECT_CEILING": os.pathsep.join([str(elsewhere), str(tmp_path / "x")])}
    assert find_project(None, cwd=deep, environ=env).found_by == "none"


# ------------------------------------------------------------------ the project's backup


def _calibrate_save(p: Path, *extra: str):
    return runner.invoke(app, ["calibrate", str(DATA / "calibration.csv"), "--project", str(p),
                               "--save", *extra])  # fmt: skip


def test_a_users_own_bak_is_not_replaced_by_a_save_without_force(tmp_path):
    # the finding: a user's own epid.toml.bak was overwritten by --save without --force
    p, bak = tmp_path / "epid.toml", tmp_path / "epid.toml.bak"
    p.write_text("[plant]\nA = 4.909e-4\n")
    bak.write_text("my own notes\n")
    try:
        os.getxattr(p, "user.epid.backup")
    except OSError as exc:
        if exc.errno != errno.ENODATA:
            pytest.skip(f"no extended attributes on {tmp_path} ({exc.strerror})")
    r = _calibrate_save(p)
    assert "not a backup epid made" in one_line_exit_2(r)
    assert bak.read_text() == "my own notes\n" and "transducer" not in p.read_text()
    r = _calibrate_save(p, "--force")
    assert r.exit_code == 0, r.output
    assert bak.read_text() == "[plant]\nA = 4.909e-4\n"  # now epid's backup (marked)
    before = p.read_text()
    r = runner.invoke(app, ["tune", "--project", str(p), "--save"])  # epid's own: replaced
    assert r.exit_code == 0, r.output
    assert bak.read_text() == before


def test_the_project_of_an_output_folder_replaces_a_symlink_there(tmp_path):
    # demo / run write OUT/epid.toml: a symlink of that name is replaced, not written through
    from epid.projectfile import write_project_text

    outside = tmp_path / "mine.toml"
    outside.write_text("# mine\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "epid.toml").symlink_to(outside)
    write_project_text(out / "epid.toml", "[plant]\nA = 4.909e-4\n", force=True, follow=False)
    assert outside.read_text() == "# mine\n"
    assert not (out / "epid.toml").is_symlink()
    assert (out / "epid.toml").read_text() == "[plant]\nA = 4.909e-4\n"
