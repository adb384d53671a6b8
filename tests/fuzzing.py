"""The fuzz harness (issue 14): random command lines, project files and manifests through
``epid``, each run in a child process under a time bound and a memory cap, and held to the
command line's contract.

How a case runs
    :class:`Sandbox` starts ``tests/fuzz_server.py`` once: a fresh interpreter that imports
    numpy, scipy, pandas, matplotlib and every epid module, then forks one child per case
    (a few ms, where a fresh ``epid`` process spends 1-3 s importing). The child has a
    memory cap (``RLIMIT_AS`` = :data:`MEMORY_CAP`) and a CPU cap (:data:`CPU_BOUND`); the
    server kills its process group after :data:`TIME_BOUND` seconds of wall-clock time. A
    runaway (an endless loop, terabytes asked of malloc, a blocked read) ends that child,
    never pytest or the machine. In-process runs (``CliRunner``) were refused: a hang
    inside numpy cannot be interrupted there, a memory cap on the pytest process would
    stay with it, and warnings would go through pytest's filters, not epid's.

    Each case gets a folder of its own (:func:`case_folder`): the shipped logs under
    ``data/`` with their manifest ``data/epid-run.toml``, a complete project file
    ``p.toml``, and the odd files a user has (an empty file, binary junk, a folder, a
    symlink, a dangling one; a character device, a FIFO and a socket, :data:`SPECIALS`,
    which must stay what they are; names over 255 bytes are among the paths drawn). It is
    the child's working folder and ``HOME``; the only paths outside it a case names are
    under ``/proc``, which no process can write (the cases run as root on the team's
    machine: no path of the machine is ever an output).

The contract (:func:`check_contract`)
    exit code 0, 1 or 2; no traceback; at most one ``epid: error:`` line (exactly one for
    exit code 2); no warning printed raw by Python; at most one JSON object on stdout, and
    exactly one under ``--json`` (an error object ``{"error", "exit_code"}`` when the
    command failed with a message), strict JSON (no NaN); within the time bound and the
    memory cap. Besides: no file of the case folder that existed before is changed
    without ``--force`` (the project file only by ``--save``), and a project file that
    ``--save`` wrote loads again.

Command lines (:func:`command_line`)
    :func:`commands` walks the app: every command, every option. Each option gets values
    by its kind (:func:`option_kind`): a flag is given or not; a numeric option declared
    with ``bounded(...)`` (:func:`epid.cli.bounds.declared_ranges`) gets numbers inside,
    at and outside its range, 0, negatives, nan, inf, 1e+-300 and junk text; a choice its
    choices and junk; a path one of the case folder's files or a new name; a text option
    words a user would type (roles, column names, units) and random text. An option of a
    kind the harness does not know fails :func:`option_kind` (and so a test), as does a
    numeric option without a declared range. A positional argument takes the file that
    the command's ``Example:`` line names (``data/step.csv``) most of the time.

Profiles
    ``EPID_FUZZ=ci`` (the default, what ``pytest`` runs) or ``EPID_FUZZ=long``: the number
    of cases per test (:func:`examples`); ``ci`` is derandomised (the same cases each run,
    so its run time is stable), ``long`` random.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import typing
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

import typer
from hypothesis import HealthCheck, Phase, settings
from hypothesis import strategies as st

from epid.cli.bounds import Bounds, Choices, _parser

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
SERVER = Path(__file__).resolve().parent / "fuzz_server.py"

#: Wall-clock seconds a case may take. The longest legal cases (``simulate square
#: --duration 3600``, ``simulate step --hold 600``, the whole chain of ``demo`` / ``run``)
#: take 8-40 s of CPU; the machine is shared, so wall-clock time is up to 3 times that.
TIME_BOUND = 180.0
#: CPU seconds of the epid process of a case (RLIMIT_CPU; its tools have their own).
CPU_BOUND = 90
#: Address space of a case's processes (RLIMIT_AS, soft and hard). epid's largest legal
#: cases peak at about 0.4 GB resident; qemu (PIL) reserves about 1 GB.
MEMORY_CAP = 3 << 30

PROFILE = os.environ.get("EPID_FUZZ", "ci")
if PROFILE not in ("ci", "long"):
    raise RuntimeError(f"EPID_FUZZ={PROFILE!r}: choose ci or long")

settings.register_profile(
    "epid-fuzz-ci",
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    print_blob=True,
)
settings.register_profile(
    "epid-fuzz-long",
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    print_blob=True,
)


def examples(ci: int, long: int, *, shrink: bool = True) -> settings:
    """Hypothesis settings with ``ci`` or ``long`` cases, by ``EPID_FUZZ``
    (``EPID_FUZZ_EXAMPLES=N``: N cases per test instead, for a run of one's own).

    ``shrink=False`` for cases of 30 s and more (the whole chain): a failure is reported
    as found, not reduced by hundreds of further runs.
    """
    n = ci if PROFILE == "ci" else long
    phases = [Phase.explicit, Phase.reuse, Phase.generate, Phase.target]
    return settings(
        settings.get_profile(f"epid-fuzz-{PROFILE}"),
        max_examples=int(os.environ.get("EPID_FUZZ_EXAMPLES", n)),
        phases=phases + [Phase.shrink, Phase.explain] if shrink else phases,
    )


# ------------------------------------------------------------------------ the sandbox


@dataclass(frozen=True)
class Run:
    """One case: what ran, and what it did."""

    argv: tuple[str, ...]
    exit_code: int
    timed_out: bool
    seconds: float
    cpu_seconds: float
    peak_rss: int
    stdout: str
    stderr: str

    def shown(self) -> str:
        return (
            f"epid {' '.join(self.argv)}\n  exit {self.exit_code}, {self.seconds:.1f} s, "
            f"{self.peak_rss / 2**20:.0f} MB\n  stdout: {self.stdout[-1500:]!r}\n"
            f"  stderr: {self.stderr[-3000:]!r}"
        )


class Sandbox:
    """The fork server (``tests/fuzz_server.py``), started once, and its cases' log."""

    def __init__(self) -> None:
        env = {k: v for k, v in os.environ.items() if not k.startswith(("EPID_", "FORCE_COLOR"))}
        # one thread per BLAS: a forked child has only the thread that forked, and the
        # two cores are shared
        env.update(
            OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", MPLBACKEND="Agg"
        )
        env.pop("NO_COLOR", None)
        # this checkout's epid, not the one pip installed editable (another worktree's):
        # `python tests/fuzz_server.py` puts tests/, not the root, first on sys.path
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
        self._proc = subprocess.Popen(
            [sys.executable, str(SERVER)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            cwd=ROOT,
            env=env,
        )
        hello = self._proc.stdout.readline()
        if not hello:
            raise RuntimeError("the fuzz server did not start (see stderr above)")
        self.runs: list[Run] = []

    def run(
        self,
        argv: Sequence[str],
        cwd: Path,
        *,
        timeout: float = TIME_BOUND,
        cpu: int = CPU_BOUND,
        python: str | None = None,
        sink: str = "",
        send: tuple[int, float] | None = None,
        env: dict[str, str] | None = None,
    ) -> Run:
        """Run ``epid ARGV`` in ``cwd`` (or, for the tests of the guards, ``python`` code).

        ``sink`` "/dev/full": its stdout cannot be written (what it printed is then lost);
        ``send`` (signal, delay s): the signal sent by pid after the delay."""
        cwd = Path(cwd)
        out, err = cwd.parent / f"{cwd.name}.stdout", cwd.parent / f"{cwd.name}.stderr"
        req = {
            "argv": list(argv),
            "cwd": str(cwd),
            "stdout": str(out),
            "stderr": str(err),
            "timeout": timeout,
            "cpu": cpu,
            "memory": MEMORY_CAP,
            "env": {"HOME": str(cwd), **(env or {})},
        }
        if python is not None:
            req["python"] = python
        if sink:
            req["sink"] = sink
        if send is not None:
            req["signal"] = [int(send[0]), float(send[1])]
        self._proc.stdin.write(json.dumps(req) + "\n")
        self._proc.stdin.flush()
        line = self._proc.stdout.readline()
        if not line:
            raise RuntimeError("the fuzz server died")
        ans = json.loads(line)
        run = Run(
            tuple(argv),
            ans["exit_code"],
            ans["timed_out"],
            ans["seconds"],
            ans["cpu_seconds"],
            ans["peak_rss"],
            out.read_text(encoding="utf-8", errors="backslashreplace"),
            err.read_text(encoding="utf-8", errors="backslashreplace"),
        )
        out.unlink()
        err.unlink()
        self.runs.append(run)
        if os.environ.get("EPID_FUZZ_LOG"):  # one JSON line per case, for a look afterwards
            with open(os.environ["EPID_FUZZ_LOG"], "a", encoding="utf-8") as f:
                errors = [ln for ln in run.stderr.splitlines() if ln.startswith("epid: error:")]
                f.write(json.dumps({"argv": run.argv, "exit_code": run.exit_code,
                                    "seconds": run.seconds, "cpu": run.cpu_seconds,
                                    "rss": run.peak_rss, "error": errors[:1]}) + "\n")  # fmt: skip
        return run

    def close(self) -> None:
        if self._proc.poll() is None:
            self._proc.stdin.close()
            try:
                self._proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()


# ------------------------------------------------------------------- the case folder

#: Files every case folder holds besides data/ (the shipped logs and their manifest):
#: name -> content (bytes), None for a folder.
ODD_FILES: dict[str, bytes | None] = {
    "empty.csv": b"",
    "junk.bin": bytes(range(256)) * 4,
    "notes.txt": b"my notes\nt,u\n",
    "utf16.csv": "t,u\n0,1\n0.01,2\n".encode("utf-16"),
    "folder": None,
    "full": None,
    "full/old.txt": b"the user's file\n",
}
LINKS = {"link.csv": "data/step.csv", "dangling.csv": "no-such-file.csv"}
#: Nodes that are no regular file, made in every case folder (a copy would read them): a
#: character device (1, 3: what /dev/null is), a FIFO and a socket. No case may replace,
#: read or block on them (issue 23): :func:`check_specials`. A FIFO as a LOG argument
#: would wait for a writer as ``cat`` does (logs may be pipes), so arguments never get it.
SPECIALS = {"dev.toml": stat.S_IFCHR, "fifo.toml": stat.S_IFIFO, "sock.csv": stat.S_IFSOCK}
FIFOS = [n for n, k in SPECIALS.items() if k == stat.S_IFIFO]
#: A name of one component over 255 bytes (the file system refuses it).
LONG_NAME = "n" * 300 + ".csv"


def _project_text() -> str:
    from epid.params import Project
    from epid.projectfile import dumps_project

    return dumps_project(Project())


@dataclass
class Template:
    """The content of every case folder, made once and copied per case."""

    path: Path
    project: str = field(default_factory=_project_text)

    def __post_init__(self) -> None:
        from epid.chain.manifest import MANIFEST, default_manifest_text

        shutil.copytree(DATA, self.path / "data")
        (self.path / "data" / MANIFEST).write_text(default_manifest_text(), encoding="utf-8")
        (self.path / "p.toml").write_text(self.project, encoding="utf-8")
        for name, content in ODD_FILES.items():
            p = self.path / name
            if content is None:
                p.mkdir()
            else:
                p.write_bytes(content)
        for name, target in LINKS.items():
            (self.path / name).symlink_to(target)


def case_folder(template: Template, root: Path, name: str) -> Path:
    """A fresh copy of the template for one case."""
    folder = Path(root) / name
    shutil.copytree(template.path, folder, symlinks=True)
    for node, kind in SPECIALS.items():
        with contextlib.suppress(PermissionError):  # not root: the case has no such node
            os.mknod(folder / node, 0o666 | kind, os.makedev(1, 3) if kind == stat.S_IFCHR else 0)
    return folder


def check_specials(folder: Path, run: Run) -> None:
    """The device, the FIFO and the socket of the case folder are still what they were
    (``--force`` or not): a write replaced none of them."""
    for node, kind in SPECIALS.items():
        try:
            mode = os.lstat(folder / node).st_mode
        except FileNotFoundError:
            continue  # not made (not root)
        assert stat.S_IFMT(mode) == kind, f"{node} was replaced:\n{run.shown()}"


def snapshot(folder: Path) -> dict[str, str]:
    """relative path -> sha1 of every regular file under ``folder`` (symlinks not followed)."""
    out = {}
    for p in sorted(Path(folder).rglob("*")):
        if p.is_file() and not p.is_symlink():
            out[str(p.relative_to(folder))] = hashlib.sha1(p.read_bytes()).hexdigest()
    return out


# ----------------------------------------------------------------------- the contract

_RAW_WARNING = re.compile(r"^\S.*:\d+: \w*Warning: ", re.M)


def _strict_json(text: str) -> Any:
    def refuse(name: str) -> Any:
        raise ValueError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


def check_contract(
    run: Run, *, json_out: bool, quiet: bool = False, bare_group: bool = False
) -> None:
    """Assert the command line's contract on one case (see the module docstring).

    ``bare_group``: the line names a group and no sub-command (``epid``, ``epid
    simulate``), which shows the group's help on stderr with exit code 2, as click does
    (a deliberate choice of epid.cli.group: the list of commands is the useful answer).
    """
    shown = run.shown()
    if bare_group and run.exit_code == 2 and run.stderr.startswith("Usage: "):
        assert not run.stdout and "Traceback" not in run.stderr, shown
        return
    assert not run.timed_out, f"no answer within {TIME_BOUND:g} s (killed):\n{shown}"
    if run.exit_code == -signal.SIGXCPU:
        raise AssertionError(f"more than {CPU_BOUND} s of CPU (killed):\n{shown}")
    if run.exit_code < 0:
        why = signal.Signals(-run.exit_code).name
        raise AssertionError(f"killed by {why} (memory cap {MEMORY_CAP >> 20} MB?):\n{shown}")
    assert run.exit_code in (0, 1, 2), f"exit code {run.exit_code}:\n{shown}"
    for stream in (run.stderr, run.stdout):
        assert "MemoryError" not in stream, f"out of memory (cap {MEMORY_CAP >> 20} MB):\n{shown}"
        assert "Traceback (most recent call last)" not in stream, f"a traceback:\n{shown}"
    errors = [ln for ln in run.stderr.splitlines() if ln.startswith("epid: error:")]
    assert len(errors) <= 1, f"{len(errors)} error lines:\n{shown}"
    if run.exit_code == 2:
        assert len(errors) == 1, f"exit 2 without a one-line error:\n{shown}"
    if run.exit_code == 1:
        assert errors or run.stdout.strip(), f"exit 1 without a word:\n{shown}"
    assert not _RAW_WARNING.search(run.stderr), f"a warning printed raw by Python:\n{shown}"
    if quiet:
        extra = [ln for ln in run.stderr.splitlines() if ln and not ln.startswith("epid: error:")]
        assert not extra, f"-q, yet more than the error on stderr:\n{shown}"
    text = run.stdout.strip()
    if json_out:
        try:
            obj = _strict_json(text)
        except ValueError as exc:
            raise AssertionError(
                f"--json: stdout is not one JSON object ({exc}):\n{shown}"
            ) from None
        assert isinstance(obj, dict), f"--json: not an object:\n{shown}"
        if errors:
            assert obj.get("exit_code") == run.exit_code and isinstance(obj.get("error"), str), (
                f"--json: the error object does not match:\n{shown}"
            )
            assert "\n" not in obj["error"], shown
    elif text.startswith("{"):
        try:
            _strict_json(text)
        except ValueError as exc:
            raise AssertionError(
                f"stdout starts as JSON, not one object ({exc}):\n{shown}"
            ) from None


def check_names_a_file(run: Run, line: Line) -> None:
    """A data error (exit 1) of a command given files names the one it is about."""
    errors = [ln for ln in run.stderr.splitlines() if ln.startswith("epid: error:")]
    if run.exit_code != 1 or not errors or not line.paths:
        return
    named = [*line.paths, "epid.toml", line.project or "epid.toml"]
    assert any(p and p.rstrip("/") in errors[0] for p in named), (
        f"a data error that names none of the files {sorted(set(named))}:\n{run.shown()}"
    )


def check_files(before: dict[str, str], after: dict[str, str], run: Run, project: str | None):
    """Nothing that existed is changed without --force (the project file: by --save)."""
    if "--force" in run.argv:
        return
    changed = [p for p, h in before.items() if after.get(p, "(removed)") != h and p != project]
    assert not changed, f"changed without --force: {changed}\n{run.shown()}"
    if project is not None and project in before and "--save" not in run.argv:
        assert after.get(project) == before[project], f"project changed:\n{run.shown()}"


def check_saved_project(
    folder: Path, project: str | None, before: dict[str, str], after: dict[str, str], run: Run
) -> None:
    """A project file that the run wrote (``--save``, ``params --init``) loads again."""
    from epid.errors import DataError
    from epid.projectfile import load_project

    if project is None or project not in after or after[project] == before.get(project):
        return
    if not {"--save", "--init"} & set(run.argv):  # another output of the same name
        return
    path = folder / project
    try:
        load_project(path)
    except DataError as exc:
        raise AssertionError(f"--save left a project file that does not load: {exc}\n"
                             f"{run.shown()}") from None  # fmt: skip


# --------------------------------------------------------------------- command lines


class Uncovered(Exception):
    """An option of a kind the harness has no values for."""


@dataclass(frozen=True)
class Command:
    """One command of the app (a leaf, or a group such as ``simulate`` or the root)."""

    path: tuple[str, ...]
    params: tuple[Any, ...]
    example: tuple[str, ...] = ()
    group: bool = False
    subcommands: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        return " ".join(self.path) or "(epid)"

    def options(self) -> list[Any]:
        return [p for p in self.params if p.param_type_name == "option"]

    def arguments(self) -> list[Any]:
        return [p for p in self.params if p.param_type_name == "argument"]


def _example(cmd: Any) -> tuple[str, ...]:
    for line in (cmd.help or "").splitlines():
        line = line.strip()
        if line.startswith("Example: epid "):
            return tuple(line.removeprefix("Example: epid ").split())
    return ()


def commands(app: typer.Typer) -> list[Command]:
    """Every command and group of ``app``, the root first."""
    root = typer.main.get_command(app)
    out: list[Command] = []

    def walk(cmd: Any, path: tuple[str, ...]) -> None:
        subs = getattr(cmd, "commands", None)
        params = tuple(cmd.params)
        out.append(Command(path, params, _example(cmd), subs is not None, tuple(subs or ())))
        for name, sub in (subs or {}).items():
            walk(sub, (*path, name))

    walk(root, ())
    return out


def root_options(app: typer.Typer) -> list[Any]:
    return list(typer.main.get_command(app).params)


def _annotation(param: Any) -> tuple[Any, Any]:
    """(the annotation without None, typer's parameter info), or (None, None) on typer < 0.20."""
    td = getattr(param, "type_descriptor", None)
    if td is None:
        return None, None
    ann = td.annotation
    args = [a for a in typing.get_args(ann) if a is not type(None)]
    if typing.get_origin(ann) in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        ann = args[0] if len(args) == 1 else ann
    if typing.get_origin(ann) is list:
        ann = typing.get_args(ann)[0]
    return ann, td.parameter_info


def option_kind(param: Any) -> tuple[str, Any]:
    """What values the harness gives ``param``: ``(kind, detail)``.

    Kinds: ``flag``, ``bounded`` (a :class:`Bounds`), ``choice`` (the choices), ``path``
    (``(file_okay, dir_okay)``), ``text``, ``numbers`` (several numbers: one
    :class:`Bounds` each). Raises :class:`Uncovered` otherwise, and for a
    number that did not declare its range.
    """
    parser = _parser(param)
    if isinstance(parser, Bounds):
        return "bounded", parser
    if isinstance(parser, Choices):
        return "choice", tuple(parser.choices)
    if getattr(param, "is_flag", False):
        return "flag", None
    ann, info = _annotation(param)
    if ann is None:  # typer on click: the click type
        kind = type(getattr(param, "type", None)).__name__
        if kind == "Path":
            return "path", (param.type.file_okay, param.type.dir_okay)
        if kind == "Choice":
            return "choice", tuple(param.type.choices)
        if kind == "StringParamType":
            return "text", None
        raise Uncovered(f"{param.opts}: click type {kind}")
    if isinstance(ann, type) and issubclass(ann, Enum):
        return "choice", tuple(str(e.value) for e in ann)
    if ann is Path:
        return "path", (info.file_okay, info.dir_okay)
    if ann is str:
        return "text", None
    if typing.get_origin(ann) is tuple and set(typing.get_args(ann)) <= {int, float}:
        # nargs > 1 (``--sensor-range LO HI``): bounded() takes one number, so the command
        # checks these itself; each gets the numbers of an unbounded option
        return "numbers", tuple(Bounds(None, None, integer=a is int) for a in typing.get_args(ann))
    if ann in (int, float):
        raise Uncovered(
            f"{param.opts[0]}: a number without a declared range; declare it with "
            "epid.cli.bounds.bounded(...)"
        )
    raise Uncovered(f"{param.opts[0]}: no fuzz values for {ann!r}")


# --- values


def _number(x: float) -> str:
    return repr(float(x)) if x != int(x) or abs(x) >= 1e16 else str(int(x))


SPECIAL_NUMBERS = ("0", "-0", "0.0", "nan", "-nan", "NaN", "inf", "-inf", "Infinity", "1e300",
                   "-1e300", "1e-300", "-1e-300", "1e308", "1e309", "-1e309", "5e-324", "-1",
                   "1", "1e3", "1e-3", "0x10", "1_000", "1,5", "", " ", "abc", "1e",
                   "--")  # fmt: skip
JUNK_TEXT = st.text(
    alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12
)

# Each value strategy has two faces: ``hostile=False`` gives what a user means to type (a
# number inside the range, a listed choice, a fitting path), so that a line gets past the
# parsing into the work; ``hostile=True`` anything (out of range, nan, junk, /proc).
# :func:`command_line` draws one face per line.


def number_text(b: Bounds, hostile: bool) -> st.SearchStrategy[str]:
    """Text for a bounded option: inside and at its range, or just outside it and junk."""
    lo = b.lo if b.lo is not None else -1e300
    hi = b.hi if b.hi is not None else 1e300
    if b.integer:
        lo_i, hi_i = int(lo), int(hi)
        inside = st.one_of(st.integers(lo_i, hi_i), st.sampled_from([lo_i, hi_i])).map(str)
        if not hostile:
            return inside
        edges = st.sampled_from([lo_i - 1, hi_i + 1, 2**64, -(2**63)]).map(str)
        odd = st.sampled_from([f"{lo_i}.0", f"{hi_i}.5", "1e3", "1.5", f"{hi_i:e}"])
        return st.one_of(inside, edges, odd, st.sampled_from(SPECIAL_NUMBERS), JUNK_TEXT)
    inside = st.one_of(st.floats(lo, hi, allow_nan=False), st.sampled_from([lo, hi]))
    if b.lo is None and b.hi is None:  # no range: numbers of everyday size, mostly
        inside = st.one_of(st.floats(-10, 10), st.floats(-1e6, 1e6), st.floats(lo, hi))
    elif lo > 0:  # log-uniform over the decades, too
        inside = st.one_of(inside, st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10**e))
    inside = inside.filter(lambda x: lo <= x <= hi).map(_number)
    if not hostile:
        return inside
    edges = st.sampled_from(
        [math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf),
         lo - abs(lo) * 1e-6 - 1e-12, hi * (1 + 1e-6) + 1e-12, -hi, 10 * hi]
    ).map(_number)  # fmt: skip
    anything = st.floats(allow_nan=True, allow_infinity=True).map(repr)
    return st.one_of(inside, edges, anything, st.sampled_from(SPECIAL_NUMBERS), JUNK_TEXT)


def _vocabulary() -> dict[str, list[str]]:
    """What a user types into a text option, by the placeholder of its metavar: column
    names (NAME), indices (N), roles (ROLE), units (UNIT); and all of it (``words``)."""
    from epid.laws.registry import LAWS
    from epid.logs import ROLES, UNITS

    heads: list[str] = []
    for f in sorted(DATA.glob("*.csv")):
        heads += f.read_text(encoding="utf-8").splitlines()[0].split(",")
    names = list(dict.fromkeys([*heads, *(h.split(" [")[0] for h in heads)]))
    units = list(dict.fromkeys(u for group in UNITS.values() for u in group))
    vocab = {"NAME": names, "N": [str(i) for i in range(8)], "ROLE": list(ROLES), "UNIT": units}
    vocab["words"] = list(dict.fromkeys([*vocab["ROLE"], *names, *units, *LAWS, *vocab["N"],
                                         "epid", "my_ctrl", "A", "B"]))  # fmt: skip
    return vocab


VOCABULARY = _vocabulary()
WORDS = VOCABULARY["words"]


def _metavar_values(metavar: str) -> st.SearchStrategy[str] | None:
    """Values a metavar names: ``s|ms`` its alternatives, ``ROLE=NAME|N`` a role and a
    column name or index; None when it names nothing (``TEXT``)."""

    def side(text: str) -> st.SearchStrategy[str] | None:
        alts = text.split("|")
        if all(a in VOCABULARY for a in alts):
            return st.sampled_from([v for a in alts for v in VOCABULARY[a]])
        if not text or any(a.isupper() and len(a) > 2 for a in alts):  # TEXT, PATH, ...
            return None
        return st.sampled_from(alts)

    left, eq, right = metavar.partition("=")
    if eq:
        a, b = side(left), side(right)
        return None if a is None or b is None else st.builds("{}={}".format, a, b)
    return side(metavar)


def text_value(param: Any, hostile: bool) -> st.SearchStrategy[str]:
    """What the option's metavar names (``s|ms``, ``ROLE=UNIT``), a word a user might
    type, or (hostile) a mistyped pair and random text."""
    word = st.sampled_from(WORDS)
    named = _metavar_values(param.metavar or "")
    usual = st.one_of(named, named, word) if named is not None else word
    if not hostile:
        return usual
    sep = st.sampled_from(["=", ":", "= ", "==", ""])
    pair = st.builds(lambda a, b, s: f"{a}{s}{b}", word, word, sep)
    return st.one_of(usual, pair, JUNK_TEXT)


#: Paths a case may name: the case folder's own files and folders, new names in it (with
#: suffixes of every kind), and places under /proc, which nothing can write.
EXISTING_FILES = ["data/step.csv", "data/calibration.csv", "data/sweep.csv", "data/ramp.csv",
                  "data/ramp_loaded.csv", "data/friction.csv", "data/square.csv", "p.toml",
                  "data/README.md", "data/epid-run.toml", *[n for n, c in ODD_FILES.items()
                  if c is not None], *LINKS]  # fmt: skip
FOLDERS = ["data", "folder", "full", ".", "data/", "new-folder", "new/deep/folder"]
NEW_NAMES = ["out.csv", "fig.png", "fig", "fig.svg", "fig.pdf", "fig.xyz", "fig.PNG", "new.toml",
             "x", "sub/missing/x.csv", "full/old.txt", "a b.csv", "ünï.toml", "folder/x.png",
             "-dash.csv", ".hidden", "data/step.csv.tmp"]  # fmt: skip
OUTSIDE = ["/proc/epid-fuzz", "/proc/epid-fuzz/x.csv", "/proc/self/status", "/proc"]


def _component() -> st.SearchStrategy[str]:
    alphabet = st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00/")
    return st.text(alphabet, min_size=1, max_size=8).filter(lambda s: s not in (".", ".."))


def path_value(file_okay: bool, dir_okay: bool, hostile: bool) -> st.SearchStrategy[str]:
    """A path for a path option or argument (inside the case folder, or under /proc)."""
    files = st.sampled_from(EXISTING_FILES)
    folders = st.sampled_from(FOLDERS)
    new = st.sampled_from(NEW_NAMES)
    # p.toml (a complete project file) as often as all the others: --project takes it
    fitting = [files, new, st.just("p.toml")] if file_okay else []
    fitting += [folders] if dir_okay else []
    if not hostile:
        return st.one_of(*fitting)
    rand = st.lists(_component(), min_size=1, max_size=3).map("/".join)
    kinds = st.sampled_from([*SPECIALS, LONG_NAME, f"full/{LONG_NAME}", "dangling.csv"])
    return st.one_of(files, folders, new, rand, st.sampled_from(OUTSIDE), kinds)


_CACHE: dict[tuple[int, str, bool], st.SearchStrategy] = {}  # built once per parameter (speed)


def _cached(param: Any, what: str, hostile: bool, build: Any) -> st.SearchStrategy:
    key = (id(param), what, hostile)
    if key not in _CACHE:
        _CACHE[key] = build()
    return _CACHE[key]


def value_strategy(param: Any, hostile: bool) -> st.SearchStrategy[str]:
    """The value of one option or argument, by its kind (:func:`option_kind`)."""
    kind, detail = option_kind(param)
    if kind == "bounded":
        return number_text(detail, hostile)
    if kind == "choice":
        listed = st.sampled_from(detail)
        return st.one_of(listed, listed.map(str.lower), JUNK_TEXT) if hostile else listed
    if kind == "path":
        return path_value(*detail, hostile)
    if kind == "text":
        return text_value(param, hostile)
    raise Uncovered(f"{param.opts[0]}: {kind} has no value")


def option_values(param: Any, hostile: bool) -> st.SearchStrategy[list[str]]:
    """The tokens of one option as given on a command line (its flag and value(s))."""
    return _cached(param, "option", hostile, lambda: _option_values(param, hostile))


def _option_values(param: Any, hostile: bool) -> st.SearchStrategy[list[str]]:
    kind, detail = option_kind(param)
    if kind == "flag":
        return st.sampled_from([*param.opts, *param.secondary_opts]).map(lambda f: [f])
    if kind == "numbers":
        values = st.tuples(*(number_text(b, hostile) for b in detail)).map(list)
        return st.tuples(st.sampled_from(list(param.opts)), values).map(lambda fv: [fv[0], *fv[1]])
    one = st.tuples(st.sampled_from(list(param.opts)), value_strategy(param, hostile)).map(list)
    if param.multiple:
        return st.lists(one, min_size=1, max_size=3).map(lambda xs: [t for x in xs for t in x])
    if not hostile:
        return one
    twice = st.tuples(one, one).map(lambda xy: xy[0] + xy[1])  # the same option twice
    return st.one_of(one, one, one, one, twice)


def argument_values(param: Any, example: Sequence[str], hostile: bool) -> st.SearchStrategy:
    """A positional argument: the file the command's example names, or any path."""
    return _cached(param, "argument", hostile, lambda: _argument_values(param, example, hostile))


def _argument_values(param: Any, example: Sequence[str], hostile: bool) -> st.SearchStrategy:
    kind, detail = option_kind(param)
    named = [t for t in example if not t.startswith("-") and (ROOT / t).exists()]
    if not named and kind == "path":
        named = ["data/step.csv"] if detail[0] else ["data"]
    usual = st.sampled_from(named) if named else value_strategy(param, False)
    odd = value_strategy(param, True).filter(lambda v: v not in FIFOS)  # a pipe waits
    value = st.one_of(usual, usual, odd) if hostile else usual
    return value.map(lambda v: [v])


@dataclass(frozen=True)
class Line:
    """A drawn command line and what the contract needs to know about it."""

    argv: tuple[str, ...]
    options: frozenset[str]  # the options given (their first name)
    json_out: bool
    quiet: bool
    project: str | None  # the project file it names (--project), relative to the folder
    bare_group: bool = False  # a group without a sub-command: its help, exit 2 (click)
    paths: tuple[str, ...] = ()  # the values of its path options and arguments


def group_extras(cmd: Command) -> list[list[str]]:
    """What follows a group on its lines: nothing, --help, an unknown sub-command or
    option, a sub-command's --help, or one of the group's own options alone."""
    own = [[p.opts[0]] for p in cmd.params]
    return [[], ["--help"], ["bogus"], ["--bogus"], ["-x", "1"], [*cmd.subcommands[:1], "--help"],
            *own]  # fmt: skip


def _takes_value(p: Any) -> bool:
    return p.param_type_name == "option" and option_kind(p)[0] != "flag"


@st.composite
def command_line(draw: st.DrawFn, cmd: Command, root: Sequence[Any]) -> Line:
    """One command line for ``cmd`` (see the module docstring).

    ``root``: the app's own options. A command's line may start with those that set how
    it runs (``-q``, ``-v``); those that act alone (``--version``, the completion
    options) are drawn in the root's own lines, a group's lines being its own options
    alone, ``--help``, an unknown sub-command or an unknown option.
    """
    argv: list[str] = []
    quiet = False
    for p in root:
        if option_kind(p)[0] == "flag" and p.expose_value and not p.is_eager:
            if draw(st.integers(0, 5)) == 0:
                argv.append(draw(_cached(p, "flag", False, lambda p=p: st.sampled_from(p.opts))))
                quiet |= p.name == "quiet"
    argv += cmd.path
    if cmd.group:
        extra = draw(st.sampled_from(group_extras(cmd)))
        given = frozenset(t for t in extra if t.startswith("-"))
        return Line(tuple(argv + extra), given, False, False, None, bare_group=not extra)
    hostile = draw(st.booleans())
    given: set[str] = set()
    paths: list[str] = []
    for p in cmd.arguments():
        if not hostile or draw(st.integers(0, 15)):  # rarely missing
            tokens = draw(argument_values(p, cmd.example, hostile))
            argv += tokens
            given.add(p.opts[0])
            paths += tokens if option_kind(p)[0] == "path" else []
    opts = cmd.options()
    chosen = [p for p in opts if draw(st.booleans())]
    if draw(st.booleans()):
        chosen = draw(st.permutations(chosen))
    project = None
    for p in chosen:
        tokens = draw(option_values(p, hostile))
        argv += tokens
        given.add(p.opts[0])
        if option_kind(p)[0] == "path":
            paths += tokens[1::2]
        if p.name == "project":
            project = tokens[-1]
    tail = draw(st.integers(0, 30)) if hostile else 99
    valued = [p for p in opts if _takes_value(p)]
    if tail == 0:
        argv.append("--help")
    elif tail == 1:
        argv.append("--no-such-option")
    elif tail == 2 and valued:  # an option whose value is missing, at the end
        argv.append(draw(st.sampled_from(valued)).opts[0])
    helped = "--help" in argv or "-h" in argv
    json_out = "--json" in argv and not helped
    return Line(tuple(argv), frozenset(given), json_out, quiet and not helped, project,
                paths=tuple(paths))  # fmt: skip


def check_case(
    box: Sandbox,
    template: Template,
    root: Path,
    line: Line,
    n: int,
    files: dict[str, bytes] | None = None,
) -> Run:
    """Run one command line in a fresh case folder (with ``files`` written into it:
    relative path -> content) and check everything."""
    folder = case_folder(template, root, f"case{n}")
    try:
        for name, content in (files or {}).items():
            (folder / name).write_bytes(content)
        before = snapshot(folder)
        run = box.run(line.argv, folder)
        check_contract(run, json_out=line.json_out, quiet=line.quiet, bare_group=line.bare_group)
        check_names_a_file(run, line)
        project = _relative(line.project) if line.project else "epid.toml"
        after = snapshot(folder)
        check_specials(folder, run)
        check_files(before, after, run, project)
        check_saved_project(folder, project, before, after, run)
        return run
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _relative(path: str) -> str | None:
    """A path of the case folder as :func:`snapshot` names it; None outside the folder."""
    return None if Path(path).is_absolute() else os.path.normpath(path)


def summary(runs: Iterable[Run]) -> str:
    runs = list(runs)
    if not runs:
        return "no cases"
    codes = {c: sum(r.exit_code == c for r in runs) for c in sorted({r.exit_code for r in runs})}
    slow = max(runs, key=lambda r: r.seconds)
    big = max(runs, key=lambda r: r.peak_rss)
    return (
        f"{len(runs)} cases, exit codes {codes}, total {sum(r.seconds for r in runs):.0f} s; "
        f"slowest {slow.seconds:.1f} s (cpu {slow.cpu_seconds:.1f} s: epid {' '.join(slow.argv)}); "
        f"largest {big.peak_rss / 2**20:.0f} MB (epid {' '.join(big.argv)})"
    )


def temporary_root() -> Path:
    return Path(tempfile.mkdtemp(prefix="epid-fuzz-"))


# ---------------------------------------------------------------------- TOML files


def toml_value(v: Any) -> str:
    """One TOML value (floats: nan and inf as TOML writes them; tables inline)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return (
            "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        )
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    if hasattr(v, "isoformat"):
        return v.isoformat()
    raise TypeError(v)


def toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k, ensure_ascii=False)


def toml_text(sections: dict[str, dict[str, Any]]) -> str:
    """``{"section.sub": {key: value}}`` as TOML text, one ``[section.sub]`` table each."""
    lines = []
    for name, body in sections.items():
        lines.append("[" + ".".join(toml_key(part) for part in name.split(".")) + "]")
        lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in body.items()]
        lines.append("")
    return "\n".join(lines)


TEXT = st.text(st.characters(codec="utf-8", exclude_categories=("Cs", "Cc")), max_size=10)
ODD_VALUES = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 5e-324, 1e-300]),
    st.integers(-(2**63), 2**63 - 1),
    st.sampled_from([0, 1, -1, 2**63 - 1, -(2**63)]),
    st.floats(allow_nan=True, allow_infinity=True),
    TEXT,
    st.booleans(),
    st.lists(st.floats(-10, 10), max_size=3),
    st.dictionaries(st.sampled_from(["a", "value", "unit"]), st.floats(-1, 1), max_size=2),
    st.datetimes().map(lambda d: d.replace(microsecond=0)),
)


def key_values(default: float, lo: float, hi: float, hostile: bool) -> st.SearchStrategy[Any]:
    """Values for a project key with plausible range ``lo .. hi``: inside it (its ends,
    log-uniform over its decades, the default); hostile, also the default times 10^k, 0,
    its negative, or a value of another type."""
    inside = [st.sampled_from([lo, hi, default]), st.floats(lo, hi)]
    if lo > 0:
        inside.append(
            st.floats(math.log10(lo), math.log10(hi)).map(lambda e: min(hi, max(lo, 10**e)))
        )
    if not hostile:
        return st.one_of(*inside)
    base = default if default else 1.0
    return st.one_of(
        *inside,
        st.integers(-300, 300).map(lambda k: base * 10.0**k),
        st.integers(-3, 3).map(lambda k: base * 10.0**k),
        st.just(-base),
        st.just(0.0),
        ODD_VALUES,
    )


def _fields() -> dict[str, dict[str, tuple[float, float, float]]]:
    """section -> {key: (default, lo, hi)} of the project file (epid.params)."""
    from dataclasses import fields

    from epid.params import SECTIONS, parameter_range

    return {
        name: {
            f.name: (float(getattr(default, f.name)), *parameter_range(name, f.name)[:2])
            for f in fields(cls)
        }
        for name, (_attr, cls, default) in SECTIONS.items()
    }


@st.composite
def project_sections(draw: st.DrawFn) -> dict[str, dict[str, Any]]:
    """A project file's tables: known sections and keys with values inside their ranges,
    or (hostile) values near and far from them and of every TOML type, an unknown
    section, key or source now and then."""
    known = _fields()
    hostile = draw(st.booleans())
    out: dict[str, dict[str, Any]] = {}
    for name in draw(st.lists(st.sampled_from(sorted(known)), unique=True, max_size=5)):
        keys = draw(st.lists(st.sampled_from(sorted(known[name])), unique=True, min_size=1,
                             max_size=6))  # fmt: skip
        out[name] = {k: draw(key_values(*known[name][k], hostile)) for k in keys}
        if hostile and draw(st.integers(0, 9)) == 0:
            out[name][draw(st.sampled_from(["K_r", "mass", "t_p", "", "A A"]))] = 1.0
    extra = draw(st.integers(0, 12)) if hostile else -1
    if extra == 0:
        out[draw(st.sampled_from(["plants", "friction", "controller.fast", "Plant"]))] = {"A": 1.0}
    elif extra == 1:
        keys = [f"{s}.{k}" for s, ks in known.items() for k in ks]
        out["sources"] = {
            draw(st.sampled_from([*keys, "plant", "x.y"])): draw(st.one_of(TEXT, ODD_VALUES))
        }
    return out


@st.composite
def broken_toml(draw: st.DrawFn, text: str) -> bytes:
    """``text`` broken the ways a hand edit or a bad copy breaks a file."""
    how = draw(st.sampled_from(["cut", "insert", "duplicate", "no-equals", "bytes", "utf16",
                                "bom", "empty", "long", "nul"]))  # fmt: skip
    data = text.encode("utf-8")
    lines = text.splitlines()
    at = draw(st.integers(0, max(0, len(data) - 1)))
    if how == "cut":
        return data[:at]
    if how == "insert":
        return (
            data[:at]
            + draw(st.sampled_from([b"[", b"]", b"=", b'"', b"\n=\n", b"[[x]]", b"{"]))
            + data[at:]
        )
    if how == "duplicate" and lines:
        i = draw(st.integers(0, len(lines) - 1))
        return "\n".join([*lines[: i + 1], lines[i], *lines[i + 1 :]]).encode()
    if how == "no-equals":
        return text.replace("=", " ", 1).encode()
    if how == "bytes":
        return data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at:]
    if how == "utf16":
        return text.encode("utf-16")
    if how == "bom":
        return b"\xef\xbb\xbf" + data
    if how == "long":
        return data + b"# " + b"x" * 300_000 + b"\n"
    if how == "nul":
        return data[:at] + b"\x00" + data[at:]
    return b""


@st.composite
def project_file(draw: st.DrawFn) -> bytes:
    """A random project file: valid TOML mostly (see :func:`project_sections`), broken now
    and then (:func:`broken_toml`)."""
    text = toml_text(draw(project_sections()))
    if draw(st.integers(0, 4)) == 0:
        return draw(broken_toml(text))
    return text.encode("utf-8")


@st.composite
def manifest_file(draw: st.DrawFn) -> bytes:
    """A random ``epid-run.toml`` for the logs of ``data/`` (:mod:`epid.chain.manifest`)."""
    from epid.chain.manifest import EXPERIMENTS
    from epid.logs import ROLES

    files = sorted(p.name for p in DATA.glob("*.csv"))
    word = st.sampled_from(WORDS)
    out: dict[str, dict[str, Any]] = {}
    for name in draw(st.lists(st.sampled_from(EXPERIMENTS), unique=True, max_size=4)):
        body: dict[str, Any] = {}
        if draw(st.integers(0, 9)):
            odd = st.sampled_from(["missing.csv", ".", "../p.toml", "README.md", ""])
            body["file"] = draw(st.one_of(st.sampled_from(files), st.sampled_from(files), odd,
                                          ODD_VALUES))  # fmt: skip
        if draw(st.booleans()):
            roles = st.sampled_from([*ROLES, "q", ""])
            value = st.one_of(word, st.integers(-2, 9), ODD_VALUES)
            body["columns"] = draw(st.dictionaries(roles, value, max_size=3))
        if draw(st.booleans()):
            roles = st.sampled_from([*ROLES, "q"])
            body["units"] = draw(st.dictionaries(roles, st.one_of(word, ODD_VALUES), max_size=2))
        if draw(st.integers(0, 3)) == 0:
            body["valve"] = draw(st.one_of(st.sampled_from(["A", "B", "a", "C", ""]), ODD_VALUES))
        if draw(st.integers(0, 3)) == 0:
            body["loaded"] = draw(st.one_of(st.booleans(), ODD_VALUES))
        if draw(st.integers(0, 12)) == 0:
            body["colums"] = {"u": "u_A"}
        out[name] = body
    if draw(st.integers(0, 12)) == 0:
        out["steps"] = {"file": "step.csv"}
    text = toml_text(out)
    if draw(st.integers(0, 5)) == 0:
        return draw(broken_toml(text))
    return text.encode("utf-8")


# ------------------------------------------------- lines for project files and manifests


def reads_project(cmd: Command) -> bool:
    return any(p.name == "project" for p in cmd.params)


def example_line(cmd: Command) -> list[str]:
    """The command's ``Example:`` line, its positional arguments replaced by files of the
    case folder when the example's do not exist there (``rig-logs/`` -> ``data``)."""
    tokens = list(cmd.example[len(cmd.path) :])
    args = cmd.arguments()
    for i, p in enumerate(args):
        if i < len(tokens) and not tokens[i].startswith("-"):
            if not (ROOT / tokens[i]).exists():
                kind, detail = option_kind(p)
                tokens[i] = "data/step.csv" if kind == "path" and detail[0] else "data"
        else:
            tokens.insert(i, "data/step.csv" if option_kind(p)[1][0] else "data")
    return [*cmd.path, *tokens]


@st.composite
def project_line(draw: st.DrawFn, cmds: Sequence[Command]) -> Line:
    """A command that reads the project, as in its example or alone, naming the file by
    ``--project p.toml`` or (the lookup's default) as ``./epid.toml``; with ``--json``
    and ``--save`` now and then."""
    cmd = draw(st.sampled_from(list(cmds)))
    argv = example_line(cmd)
    if draw(st.integers(0, 2)):  # the command alone (with its positional arguments)
        argv = argv[: len(cmd.path) + len(cmd.arguments())]
    if "--project" in argv:  # the example's own project file: ours instead
        i = argv.index("--project")
        del argv[i : i + 2]
    names = {o for p in cmd.params for o in p.opts}
    explicit = draw(st.integers(0, 2)) > 0
    project = "p.toml" if explicit else "epid.toml"
    if explicit:
        argv += ["--project", project]
    for flag in ("--json", "--save"):
        if flag in names and flag not in argv and draw(st.booleans()):
            argv.append(flag)
    return Line(tuple(argv), frozenset(), "--json" in argv, False, project)


def check_project_refused(folder_root: Path, content: bytes, run: Run, line: Line) -> None:
    """A project file that does not load is an error naming it, never the paper's values."""
    from epid.errors import DataError
    from epid.projectfile import load_project

    probe = Path(tempfile.mkdtemp(dir=folder_root)) / Path(line.project).name
    probe.write_bytes(content)
    try:
        load_project(probe)
    except DataError:
        pass
    else:
        return
    finally:
        shutil.rmtree(probe.parent, ignore_errors=True)
    assert run.exit_code in (1, 2), f"a broken project file, yet exit 0:\n{run.shown()}"
    errors = [ln for ln in run.stderr.splitlines() if ln.startswith("epid: error:")]
    assert errors and line.project in errors[0], f"the error names no project file:\n{run.shown()}"
