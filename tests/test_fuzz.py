"""The fuzz harness (issue 14): every option of every command, random project files and
random ``epid run`` manifests, each case in a child process under a time bound and a
memory cap, held to the command line's contract (tests/fuzzing.py says how).

``EPID_FUZZ=long python -m pytest tests/test_fuzz.py`` runs the long profile.
"""

from __future__ import annotations

import itertools
import os
import shutil
import signal
import subprocess
import time

import pytest
from hypothesis import Phase, given, settings
from hypothesis import strategies as st

from epid.cli.app import app
from tests.fuzzing import (
    MEMORY_CAP,
    PROFILE,
    Line,
    Sandbox,
    Template,
    Uncovered,
    case_folder,
    check_case,
    check_contract,
    check_project_refused,
    check_specials,
    command_line,
    commands,
    examples,
    group_extras,
    manifest_file,
    option_kind,
    project_file,
    project_line,
    reads_project,
    root_options,
    summary,
    temporary_root,
)

COMMANDS = commands(app)
_N = itertools.count(10**6)  # case folder numbers of the project and manifest tests
ROOT_OPTIONS = root_options(app)

#: Cases per command (CI profile, long profile). The commands that run the whole chain
#: take 30-40 s a case that gets past their checks; every other command 0.1-1 s (8-20 s at
#: the far ends of a range: an hour of simulated square wave).
CHAIN = ("demo", "run")
DEFAULT_BUDGET = (10, 300)
BUDGET = {name: (1, 20) for name in CHAIN}


@pytest.fixture(scope="module")
def sandbox():
    box = Sandbox()
    yield box
    box.close()
    print(f"\nfuzz ({PROFILE}): {summary(box.runs)}")


@pytest.fixture(scope="module")
def folders():
    root = temporary_root()
    template = Template(root / "template")
    yield template, root
    shutil.rmtree(root, ignore_errors=True)


# ------------------------------------------------------------------ the guards themselves

RUNAWAYS = {
    # an endless loop: RLIMIT_CPU ends it (SIGXCPU) after 1 s of CPU
    "loop": ("while True: pass", "CPU"),
    # blocked without using CPU (a FIFO with no writer): the wall-clock bound kills it
    "blocked": ("import os; os.mkfifo('f'); open('f')", "killed"),
    # 10 GB asked of numpy: a MemoryError under the cap, not the machine's memory
    "memory": ("import numpy; numpy.ones(10 << 27)", "out of memory"),
    # a tool it started that hangs goes with it (the whole process group is killed); MARK
    # makes its command line this case's own (sleep 60.MARK, a number GNU sleep takes)
    "tool": ("import subprocess; subprocess.run(['sleep', '60.MARK'])", "killed"),
    "traceback": ("raise ValueError('a bug')", "traceback"),
}


@pytest.mark.parametrize("name", sorted(RUNAWAYS))
def test_the_sandbox_stops_a_runaway_and_the_contract_sees_it(name, sandbox, folders):
    code, words = RUNAWAYS[name]
    mark = f"{os.getpid()}{time.time_ns() % 10**9:09d}"
    folder = folders[1] / f"guard-{name}"
    folder.mkdir()
    t0 = time.monotonic()
    # the endless loop must meet its CPU bound before the wall-clock one, also on a loaded
    # machine where 1 s of CPU takes longer than 2 s of wall time (it failed so, on 2 busy
    # cores): 30 s of wall time for it; the others need the short wall bound
    wall = 30 if name == "loop" else 2
    run = sandbox.run([], folder, timeout=wall, cpu=1, python=code.replace("MARK", mark))
    assert time.monotonic() - t0 < wall + 8
    with pytest.raises(AssertionError, match=words):
        check_contract(run, json_out=False)
    if name == "tool":  # no sleep of this case left behind (another process's is no matter)
        assert _sleeping(mark) == []
    if name == "memory":
        assert run.peak_rss < MEMORY_CAP


def _sleeping(mark: str) -> list[str]:
    """Pids of the processes ``sleep 60.MARK`` on the machine."""
    ps = subprocess.run(["pgrep", "-f", rf"^sleep 60\.{mark}$"], capture_output=True, text=True)
    return ps.stdout.split()


def test_the_tool_guard_sees_only_its_own_sleep():
    # the guard looked for any "sleep 60" on the machine (pgrep -f '^sleep 60$'), so another
    # process's sleep 60 failed it (it did, on the shared machine); with a decoy of that
    # kind running, the old look finds it and the new one does not, yet the new one finds
    # a sleep carrying its mark
    mark = f"{os.getpid()}{time.time_ns() % 10**9:09d}"
    decoy = subprocess.Popen(["sleep", "60"])
    mine = subprocess.Popen(["sleep", f"60.{mark}"])
    try:
        time.sleep(0.2)  # both exec'd
        old = subprocess.run(["pgrep", "-f", "^sleep 60$"], capture_output=True, text=True)
        assert str(decoy.pid) in old.stdout.split()
        assert _sleeping(mark) == [str(mine.pid)]
        mine.kill()
        mine.wait()
        assert _sleeping(mark) == []
    finally:
        for p in (decoy, mine):
            p.kill()
            p.wait()


def test_every_option_of_every_command_has_fuzz_values():
    # a new command is in COMMANDS (walked from the app); an option of a kind the harness
    # does not know, or a number without a declared range, raises Uncovered here
    problems = []
    for cmd in COMMANDS:
        for p in (*cmd.params, *ROOT_OPTIONS):
            try:
                option_kind(p)
            except Uncovered as exc:
                problems.append(f"{cmd.name}: {exc}")
    assert not problems, problems
    names = {c.name for c in COMMANDS}
    assert {"(epid)", "simulate", "simulate square", "fit-step", "tune", "run"} <= names


def test_an_option_without_a_declared_range_is_not_covered():
    import typer

    probe = typer.Typer()

    @probe.command()
    def f(x: float = typer.Option(1.0, "--x")) -> None:  # no bounded(...): no range
        """A command with a bare float option."""

    cmd = commands(probe)[0]
    with pytest.raises(Uncovered, match="declare"):
        option_kind(next(p for p in cmd.params if p.name == "x"))


@pytest.mark.parametrize("cmd", COMMANDS, ids=lambda c: c.name)
def test_the_fuzzer_gives_every_option(cmd):
    # each option and argument is in some of 30 drawn command lines (drawn only, not run;
    # each is given in half the lines); a group's own options each make a line of theirs
    if cmd.group:
        assert all([p.opts[0]] in group_extras(cmd) for p in cmd.params)
        return
    seen = set()

    @settings(derandomize=True, max_examples=30, phases=[Phase.generate], database=None)
    @given(line=command_line(cmd, ROOT_OPTIONS))
    def draw(line):
        seen.update(line.options)

    draw()
    assert {p.opts[0] for p in cmd.params} <= seen


@pytest.mark.parametrize(
    "cmd",
    [pytest.param(c, marks=pytest.mark.long) if c.name in CHAIN else c for c in COMMANDS],
    ids=lambda c: c.name,
)  # the chain's cases (demo, run: 20-30 s each) in the long profile (conftest.py)
def test_command_lines_keep_the_contract(cmd, sandbox, folders):
    template, root = folders
    n = itertools.count()

    @examples(*BUDGET.get(cmd.name, DEFAULT_BUDGET), shrink=cmd.name not in CHAIN)
    @given(line=command_line(cmd, ROOT_OPTIONS))
    def case(line):
        check_case(sandbox, template, root, line, next(n))

    start = len(sandbox.runs)
    case()
    print(f"\n{cmd.name}: {summary(sandbox.runs[start:])}")


# the chain's commands read a project too; test_random_manifests gives run one
PROJECT_COMMANDS = [c for c in COMMANDS if not c.group and reads_project(c) and c.name not in CHAIN]


def test_every_command_that_reads_the_project_is_fuzzed_with_projects():
    assert {"tune", "export-c", "params", "fit-step", "simulate square"} <= {
        c.name for c in PROJECT_COMMANDS
    }
    for cmd in PROJECT_COMMANDS:  # each has an example line the project cases start from
        assert cmd.example, f"{cmd.name}: no 'Example: epid ...' line in its help"


@examples(25, 1000)
@given(content=project_file(), line=project_line(PROJECT_COMMANDS))
def test_random_project_files_keep_the_contract(sandbox, folders, content, line):
    template, root = folders
    run = check_case(sandbox, template, root, line, next(_N), files={line.project: content})
    check_project_refused(root, content, run, line)


@pytest.mark.long  # three chain runs (about 20 s)
@examples(3, 80, shrink=False)
@given(
    content=manifest_file(),
    extra=st.sampled_from([[], ["--json"], ["--no-pil"], ["--project", "p.toml", "--json"]]),
    project=st.one_of(st.none(), project_file()),
)
def test_random_manifests_keep_the_contract(sandbox, folders, content, extra, project):
    # run reads the manifest, and the project (--project, else ./epid.toml by the lookup):
    # now and then a random one of those too
    template, root = folders
    name = "p.toml" if "--project" in extra else "epid.toml"
    line = Line(("run", "data", *extra), frozenset(), "--json" in extra, False, name)
    files = {"data/epid-run.toml": content}
    if project is not None:
        files[name] = project
    run = check_case(sandbox, template, root, line, next(_N), files=files)
    if project is not None:
        check_project_refused(root, project, run, line)


# ------------------------------------------------------- sinks and signals (issue 23)

SIGNALLED = [c for c in COMMANDS if c.name not in CHAIN]


@examples(12, 300, shrink=False)
@given(
    line=st.sampled_from(SIGNALLED).flatmap(lambda c: command_line(c, ROOT_OPTIONS)),
    sink=st.sampled_from(["", "/dev/full"]),
    send=st.one_of(
        st.none(),
        st.tuples(
            st.sampled_from([signal.SIGTERM, signal.SIGHUP]), st.sampled_from([0.05, 0.3, 1.0, 3.0])
        ),
    ),  # fmt: skip
)
def test_sinks_and_signals_keep_the_contract(sandbox, folders, line, sink, send):
    # any command line with its stdout on /dev/full, or SIGTERM / SIGHUP by pid at some
    # moment: exit 0, 1, 2 or 128 + the signal, no traceback, at most one error line, and
    # nothing left behind: no epid-check-* folder in its TMPDIR (its tools ended with it)
    template, root = folders
    folder = case_folder(template, root, f"case{next(_N)}")
    tmp = folder / "tmp"
    tmp.mkdir()
    try:
        run = sandbox.run(line.argv, folder, sink=sink, send=send, env={"TMPDIR": str(tmp)})
        shown = run.shown()
        allowed = {0, 1, 2} | ({128 + int(send[0])} if send else set())
        assert not run.timed_out, f"no answer within the bound:\n{shown}"
        assert run.exit_code in allowed, f"exit code {run.exit_code}:\n{shown}"
        assert "Traceback (most recent call last)" not in run.stderr, f"a traceback:\n{shown}"
        errors = [ln for ln in run.stderr.splitlines() if ln.startswith("epid: error:")]
        assert len(errors) <= 1, f"{len(errors)} error lines:\n{shown}"
        if sink and run.exit_code == 0:  # a command that printed nothing on stdout
            assert not line.json_out, f"--json on a full stdout, yet exit 0:\n{shown}"
        left = sorted(p.name for p in tmp.iterdir())
        assert not [n for n in left if n.startswith("epid-")], f"left behind {left}:\n{shown}"
        check_specials(folder, run)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
