"""The project file on disk (epid/projectfile/): which file, and how --save edits it.

Issue 12 (one lookup rule; --save edits, keeps comments, a lock, a backup) and issue 14
(a missing --project is an error; a unique temporary name; a symlink written through).
The kill and concurrency tests fork this process (cheap: epid is already imported) so they
can run hundreds of times in a few seconds.
"""

from __future__ import annotations

import json
import os
import random
import signal
import time
import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

from epid.cli.app import app
from epid.errors import UsageError
from epid.params import Project
from epid.projectfile import load_project, save_project

runner = CliRunner()
DATA = Path(__file__).resolve().parent.parent / "data"

HAND = """\
# my rig, measured 2026-11-02
[plant]
A = 4.909e-4      # 25 mm bore (not the paper's 15 mm)
stroke = 0.8      # m

[transducer]
gain = 250000.0   # from the data sheet
offset = -250000.0

[friction]
unloaded = { F_s = 30.0, F_c = 20.0 }
"""


@pytest.fixture
def ceiling(tmp_path, monkeypatch):
    """No epid.toml above tmp_path is looked at (EPID_PROJECT_CEILING)."""
    monkeypatch.setenv("EPID_PROJECT_CEILING", str(tmp_path))
    monkeypatch.delenv("EPID_PROJECT", raising=False)
    return tmp_path


# ------------------------------------------------------------------------------ lookup


def test_lookup_order(tmp_path, ceiling):
    from epid.projectfile import find_project

    env = {"EPID_PROJECT_CEILING": str(tmp_path)}
    deep = tmp_path / "a" / "b"
    deep.mkdir(parents=True)
    assert find_project(None, cwd=deep, environ=env).found_by == "none"
    (tmp_path / "a" / "epid.toml").write_text("")
    c = find_project(None, cwd=deep, environ=env)
    assert c.found_by == "parent folder" and c.path == tmp_path / "a" / "epid.toml"
    (deep / "epid.toml").write_text("")
    assert find_project(None, cwd=deep, environ=env).found_by == "./epid.toml"
    other = tmp_path / "other.toml"
    other.write_text("")
    c = find_project(None, cwd=deep, environ={**env, "EPID_PROJECT": str(other)})
    assert (c.path, c.found_by) == (other, "$EPID_PROJECT")
    given = tmp_path / "given.toml"
    given.write_text("")
    c = find_project(given, cwd=deep, environ={**env, "EPID_PROJECT": str(other)})
    assert (c.path, c.found_by) == (given, "--project")


def test_ceiling_stops_the_search(tmp_path):
    from epid.projectfile import find_project

    (tmp_path / "epid.toml").write_text("")
    deep = tmp_path / "x" / "y"
    deep.mkdir(parents=True)
    env = {"EPID_PROJECT_CEILING": str(tmp_path / "x")}
    assert find_project(None, cwd=deep, environ=env).found_by == "none"
    assert find_project(None, cwd=deep, environ={}).path == tmp_path / "epid.toml"


@pytest.mark.parametrize("how", ["--project", "$EPID_PROJECT"])
def test_a_missing_project_is_a_usage_error(tmp_path, how):
    from epid.projectfile import find_project

    gone = tmp_path / "rgi.toml"
    env = {"EPID_PROJECT": str(gone)} if how != "--project" else {}
    with pytest.raises(UsageError, match="rgi.toml: project file not found") as exc:
        find_project(gone if how == "--project" else None, cwd=tmp_path, environ=env)
    assert "epid params --init" in str(exc.value) and how in str(exc.value)
    with pytest.raises(UsageError, match="folder"):
        find_project(tmp_path, cwd=tmp_path, environ={})


def test_labels():
    from epid.projectfile import ProjectChoice

    assert ProjectChoice(None, "none").label() == "project: none, the paper's defaults"
    assert ProjectChoice(Path("epid.toml"), "./epid.toml").label() == "project: ./epid.toml"
    assert ProjectChoice(Path("r.toml"), "--project").to_dict() == {
        "path": "r.toml",
        "found_by": "--project",
    }


def test_export_c_with_a_mistyped_project_exits_2(tmp_path):
    # issue 14, point 2: 'epid export-c --project rgi.toml' exported the paper's gains, exit 0
    r = runner.invoke(
        app, ["export-c", "--project", str(tmp_path / "rgi.toml"), "--out", str(tmp_path / "c")]
    )
    assert r.exit_code == 2, r.output
    assert "rgi.toml: project file not found" in r.stderr
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize(
    "args",
    [
        ["params"],
        ["tune"],
        ["fit-step", str(DATA / "step.csv")],
        ["calibrate", str(DATA / "calibration.csv")],
        ["breakaway", str(DATA / "ramp.csv")],
    ],
)
def test_every_command_says_which_project(tmp_path, ceiling, monkeypatch, args):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, [*args, "--json"])
    assert r.exit_code == 0, r.output
    assert r.stderr.splitlines()[0] == "project: none, the paper's defaults"
    assert json.loads(r.stdout)["project"] == {"path": None, "found_by": "none"}
    (tmp_path / "epid.toml").write_text("[plant]\nm_p = 0.95\n")
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert r.stderr.splitlines()[0] == "project: ./epid.toml"


def _fake_chain(calls):
    from epid.chain import ChainResult

    def fake(manifest, out, *, project=None, **kw):
        calls.append(project)
        return ChainResult(Path(out), project or Project(), report=Path(out) / "r.html")

    return fake


def test_run_and_demo_pick_up_the_local_project(tmp_path, ceiling, monkeypatch):
    # issue 12, point 1: 'epid run' ignored ./epid.toml (it used the paper's piston area)
    import epid.chain
    import epid.sim.datasets

    calls: list = []
    monkeypatch.setattr(epid.chain, "run_chain", _fake_chain(calls))
    import epid.chain.manifest

    monkeypatch.setattr(
        epid.sim.datasets, "generate", lambda folder: Path(folder).mkdir(parents=True)
    )
    monkeypatch.setattr(
        epid.chain.manifest,
        "load_manifest",
        lambda folder: epid.chain.manifest.Manifest(folder, {}),
    )
    monkeypatch.chdir(tmp_path)
    (tmp_path / "epid.toml").write_text("[plant]\nA = 4.909e-4\n")
    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "epid-run.toml").write_text("")
    r = runner.invoke(app, ["run", str(logs), "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    assert "project: ./epid.toml" in r.stderr
    assert calls[-1].plant.A == 4.909e-4
    r = runner.invoke(app, ["demo", "--out", str(tmp_path / "d")])
    assert r.exit_code == 0, r.output
    assert calls[-1].plant.A == 4.909e-4 and "project: ./epid.toml" in r.stderr


# ------------------------------------------------------------------------- provenance


def test_values_in_the_file_are_labelled_set_in_it(tmp_path):
    # issue 12, point 2: a typed value was shown as 'default: paper, Table 1'
    f = tmp_path / "rig.toml"
    f.write_text(HAND)
    p = load_project(f)
    assert p.source("plant", "A") == "set in rig.toml"
    assert p.source("friction.unloaded", "F_s") == "set in rig.toml"
    assert p.source("plant", "V") == "default: paper, Table 1"
    r = runner.invoke(app, ["params", "--project", str(f)])
    line = next(x for x in r.stdout.splitlines() if x.startswith("plant.A "))
    assert line.endswith("set in rig.toml")
    # a recorded source wins over the file label
    q = p.updated("plant", {"A": 5e-4}, source="epid x")
    assert q.source("plant", "A").startswith("epid x (")


def test_report_uses_the_same_labels(tmp_path):
    from epid.chain import ChainResult
    from epid.chain.summary import comparisons

    f = tmp_path / "rig.toml"
    f.write_text(HAND)
    p = load_project(f)
    rows = {c.quantity: c.source for c in comparisons(ChainResult(tmp_path, p))}
    assert rows["transducer gain (Eq. 9)"] == "set in rig.toml"
    assert rows["T_p, pressure time constant (Eq. 8)"] == "default: paper, identified value"


# ---------------------------------------------------------------------- --save edits


def test_save_keeps_the_users_text(tmp_path):
    # issue 12, point 3: --save dropped the comments and added every default key
    f = tmp_path / "epid.toml"
    f.write_text(HAND)
    r = runner.invoke(
        app, ["calibrate", str(DATA / "calibration.csv"), "--save", "--project", str(f)]
    )
    assert r.exit_code == 0, r.output
    new = f.read_text()
    # every line of the user's file but the two identified values is kept byte for byte
    old_lines = HAND.splitlines()
    changed = [x for x in old_lines if x not in new.splitlines()]
    assert [x.split("=")[0].strip() for x in changed] == ["gain", "offset"]
    assert "# from the data sheet" in new and "# 25 mm bore (not the paper's 15 mm)" in new
    assert new.index("[plant]") < new.index("[transducer]") < new.index("[friction]")
    data = tomllib.loads(new)
    assert set(data) == {"plant", "transducer", "friction", "sources"}  # no default added
    assert set(data["sources"]) == {"transducer.gain", "transducer.offset"}
    assert (tmp_path / "epid.toml.bak").read_text() == HAND
    p = load_project(f)
    assert abs(p.transducer.gain - 0.248e6) < 0.002e6  # the shipped log's line, Eq. 9
    # a section the file did not have goes before [sources], which stays last
    save_project(p.updated("valve", {"width": 0.21}, source="t"), f)
    new = f.read_text()
    assert new.index("[friction]") < new.index("[valve]") < new.index("[sources]")
    assert "# from the data sheet" in new


def test_save_into_a_missing_default_file_writes_only_what_changed(tmp_path):
    f = tmp_path / "epid.toml"
    save_project(Project().updated("pressure", {"T_p": 0.2}, source="t"), f)
    data = tomllib.loads(f.read_text())
    assert data["pressure"] == {"T_p": 0.2} and set(data) == {"pressure", "sources"}
    assert not (tmp_path / "epid.toml.bak").exists()


def test_unique_temporary_name_and_symlinks(tmp_path):
    # issue 14, point 4: the fixed name epid.toml.tmp destroyed a user's file of that name
    # (and wrote through a symlink of that name); a symlinked epid.toml became a plain file
    shared = tmp_path / "shared" / "rig.toml"
    shared.parent.mkdir()
    shared.write_text(HAND)
    work = tmp_path / "work"
    work.mkdir()
    link = work / "epid.toml"
    link.symlink_to(shared)
    (work / "epid.toml.tmp").write_text("my notes")
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    (shared.parent / "rig.toml.tmp").symlink_to(victim)
    p = load_project(link)
    save_project(p.updated("pressure", {"T_p": 0.2}, source="t"), link)
    assert link.is_symlink() and os.readlink(link) == str(shared)
    assert load_project(shared).pressure.T_p == 0.2
    assert "# 25 mm bore" in shared.read_text()
    assert (work / "epid.toml.tmp").read_text() == "my notes"
    assert victim.read_text() == "keep me"
    assert (shared.parent / "rig.toml.bak").read_text() == HAND
    leftovers = [x.name for x in shared.parent.iterdir() if x.name.endswith(".tmp")]
    assert leftovers == ["rig.toml.tmp"]  # only the user's own


def test_save_fsyncs_the_new_text_before_the_rename_and_the_folder_after(tmp_path, monkeypatch):
    # issue 12: "a temporary file and a rename ... and an fsync before the rename": a
    # crash after the rename must find the new text on disk, not an empty file. Recorded
    # by wrapping os.fsync and os.replace: what each fsync'd descriptor was (and held)
    f = tmp_path / "epid.toml"
    f.write_text(HAND)
    p = load_project(f)
    events = []
    fsync, replace = os.fsync, os.replace

    def rec_fsync(fd):
        path = os.readlink(f"/proc/self/fd/{fd}")
        held = Path(path).read_text() if os.path.isfile(path) else None
        events.append(("fsync", path, held))
        fsync(fd)

    def rec_replace(src, dst):
        events.append(("replace", str(src), str(dst)))
        replace(src, dst)

    monkeypatch.setattr(os, "fsync", rec_fsync)
    monkeypatch.setattr(os, "replace", rec_replace)
    save_project(p.updated("pressure", {"T_p": 0.2}, source="t"), f)
    monkeypatch.undo()
    new = f.read_text()
    assert load_project(f).pressure.T_p == 0.2
    (k,) = [i for i, e in enumerate(events) if e[0] == "replace" and e[2] == str(f)]
    tmp = events[k][1]
    assert Path(tmp).parent == tmp_path and Path(tmp).name != f.name
    # the temporary file was fsynced holding the whole new text, before its rename
    assert ("fsync", tmp, new) in events[:k]
    # and the folder after it (the rename itself on disk)
    assert ("fsync", str(tmp_path), None) in events[k + 1 :]


def test_save_refuses_a_merge_that_breaks_the_file(tmp_path):
    f = tmp_path / "epid.toml"
    f.write_text("[friction.unloaded]\nF_s = 30.0\nF_c = 20.0\n")
    p = load_project(f)
    f.write_text("[friction.unloaded]\nF_s = 10.0\nF_c = 9.0\n")  # another writer
    from epid.errors import DataError

    with pytest.raises(DataError, match="F_c"):
        save_project(p.updated("friction.unloaded", {"F_c": 25.0}, source="t"), f)
    assert f.read_text() == "[friction.unloaded]\nF_s = 10.0\nF_c = 9.0\n"


# ------------------------------------------------------------- kills and concurrency

KILLS = 240
PAIRS = 120


@pytest.fixture
def fast_dir(tmp_path):
    """A folder on tmpfs when there is one: fsync costs ~6 ms a call on this machine's disk,
    nothing on tmpfs, and a SIGKILL tests the rename, not the disk's durability."""
    import shutil
    import tempfile

    shm = Path("/dev/shm")
    if not (shm.is_dir() and os.access(shm, os.W_OK)):
        yield tmp_path
        return
    d = Path(tempfile.mkdtemp(prefix="epid-test-", dir=shm))
    try:
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


def _child(func) -> int:
    pid = os.fork()
    if pid == 0:  # pragma: no cover (the child)
        code = 0
        try:
            func()
        except BaseException:
            code = 1
        os._exit(code)
    return pid


def test_sigkill_during_save_leaves_old_or_new(fast_dir):
    """KILLS SIGKILLs at random moments of a loop of saves: the file always parses and is
    one of the texts a complete save writes (never partial)."""
    f = fast_dir / "epid.toml"
    f.write_text(HAND)

    def saves() -> None:
        i = 0
        while True:
            p = load_project(f)
            v = (0.1, 0.2)[i % 2]
            save_project(p.updated("pressure", {"T_p": v}, source="kill test"), f)
            i += 1

    save_project(load_project(f), f)  # imports tomlkit and filelock before the forks
    t0 = time.perf_counter()
    for _ in range(5):
        save_project(load_project(f).updated("plant", {"m_p": 1.0}, source="t"), f)
    one = (time.perf_counter() - t0) / 5  # one load + save, as the machine runs now
    f.write_text(HAND)
    rng = random.Random(12)
    texts = {HAND}
    killed_after_a_save = 0

    def kill_after(delay: float) -> bool:
        f.write_text(HAND)  # each kill starts from the user's file: a complete save changes it
        pid = _child(saves)
        time.sleep(delay)
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        text = f.read_text()
        tomllib.loads(text)  # parses
        assert load_project(f).pressure.T_p in (0.15, 0.1, 0.2)
        texts.add(text)
        return text != HAND

    for _ in range(KILLS):
        # from before the first save to its third
        killed_after_a_save += kill_after(rng.uniform(0.0, 3.0 * one))
    # on a loaded machine the timing estimate can be off: make sure both outcomes occur
    for k in range(50):
        if killed_after_a_save:
            break
        killed_after_a_save += kill_after((k + 4) * one)
    for _ in range(50):
        if killed_after_a_save < KILLS:
            break
        killed_after_a_save -= not kill_after(0.0)
    # the file is only ever the hand-written one or one of the two complete saves
    assert len(texts) <= 3, texts
    assert all("# 25 mm bore" in t for t in texts)
    # some kills came after a complete save, the others during the first one
    assert 0 < killed_after_a_save, killed_after_a_save
    print(f"{KILLS} SIGKILLs, {killed_after_a_save} after a complete save; file intact")


def test_simultaneous_saves_lose_nothing(fast_dir):
    """PAIRS pairs of processes, each loading the project, then saving a different section
    (as 'calibrate --save' and 'hysteresis --save' do) at the same moment: both land."""
    f = fast_dir / "epid.toml"
    f.write_text(HAND)
    save_project(load_project(f), f)  # imports tomlkit and filelock before the forks
    rng = random.Random(3)
    lost = 0
    for i in range(PAIRS):
        gain, width = 0.2e6 + i, 0.1 + i * 1e-4
        start = time.time() + 0.005

        def save(section: str, values: dict, start: float = start) -> None:
            p = load_project(f)
            while time.time() < start:
                pass
            time.sleep(rng.uniform(0, 0.002))
            save_project(p.updated(section, values, source=f"pair {section}"), f)

        a = _child(lambda: save("transducer", {"gain": gain}))  # noqa: B023
        b = _child(lambda: save("valve", {"width": width}))  # noqa: B023
        for pid in (a, b):
            _, status = os.waitpid(pid, 0)
            assert os.waitstatus_to_exitcode(status) == 0
        p = load_project(f)
        lost += (p.transducer.gain != gain) + (p.valve.width != width)
    assert lost == 0
    assert "# from the data sheet" in f.read_text()
    print(f"{PAIRS} simultaneous pairs of saves, {lost} updates lost")
