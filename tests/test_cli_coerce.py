"""epid.cli.coerce: the plain option values coerced without pydantic, exactly as typer does.

The oracle is typer's own coercion (``typer._coercion.build_runtime_param``, pydantic):
on every parameter of the app, for values of every kind (valid and not), both routes give
the same value of the same type, or the same error with the same message.
"""

from __future__ import annotations

import subprocess
import sys
from enum import Enum
from pathlib import Path

import numpy as np
import pytest
import typer
from typer._click import Context
from typer._coercion import build_runtime_param

from epid.cli import coerce
from epid.cli.app import app
from epid.cli.bounds import Choices


def _params():
    """(command path, parameter, command) of every parameter of the app, --help too."""
    root = typer.main.get_command(app)
    out = []

    def walk(cmd, path):
        ctx = Context(cmd, info_name=path or "epid")
        for p in cmd.get_params(ctx):
            out.append((path, p, cmd))
        for name, sub in getattr(cmd, "commands", {}).items():
            walk(sub, f"{path} {name}".strip())

    walk(root, "")
    return out


PARAMS = _params()


def _values(p, tmp_path):
    d = p.type_descriptor
    vals = [None, "", "x", " 1.5 ", "1e3", "-2", "0", "nan", "inf", "1,5", "1.5e400", b"abc"]
    vals += [str(tmp_path / "log.csv"), str(tmp_path), str(tmp_path / "none.csv"), "-"]
    vals += [("a", "b"), ("1", "2"), (), ["a"], ("a", 1), 3, 2.5, True]
    parser = d.parameter_info.parser
    if isinstance(parser, Choices):
        vals += list(parser.choices)
    if isinstance(d.annotation, type) and issubclass(d.annotation, Enum):
        vals += [m.value for m in d.annotation]
    return vals


def _outcome(rp, value, p, ctx):
    try:
        r = rp.coerce(value, param=p, ctx=ctx)
    except Exception as exc:  # noqa: BLE001 - the error is the outcome compared
        msg = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        return ("error", type(exc), msg)
    return ("value", type(r), r)


@pytest.mark.parametrize("path,p,cmd", PARAMS, ids=[f"{c} {p.name}" for c, p, _ in PARAMS])
def test_plain_coercion_is_typers(path, p, cmd, tmp_path):
    (tmp_path / "log.csv").write_text("t,u\n0,1\n")
    ctx = Context(cmd, info_name=path or "epid")
    mine = coerce.PlainParam(p.type_descriptor)
    theirs = build_runtime_param(p.type_descriptor)
    for v in _values(p, tmp_path):
        assert _outcome(mine, v, p, ctx) == _outcome(theirs, v, p, ctx), (path, p.name, v)


def test_the_plain_route_covers_every_plain_kind_epid_declares():
    # what may go to typer (and pydantic): flags (typer skips a bool value), the one
    # tuple option (--sensor-range) and the enum options; everything else is plain
    left = set()
    for path, p, _ in PARAMS:
        d = p.type_descriptor
        if coerce.plain_route(d) is None:
            left.add((path, p.name))
            assert d.annotation is bool or d.is_tuple or issubclass(d.annotation, Enum), (
                path,
                p.name,
                d.annotation,
            )
    # and every kind epid declares is among the plain ones (a path, a text, a list of
    # texts, a parser's value)
    plain = [p.type_descriptor for c, p, _ in PARAMS if (c, p.name) not in left]
    kinds = {d.annotation if d.parameter_info.parser is None else "parser" for d in plain}
    assert {Path, str, list[str], "parser"} <= kinds, kinds


def test_a_command_run_leaves_pydantic_unimported(tmp_path):
    """issue 11, speed: typer's pydantic coercion cost 0.07 s of CPU at each start."""
    t = np.arange(0, 4.0, 0.01)
    u = np.where(t >= 1.0, 2.5, 1.5)
    p = 0.08 + 0.22 * (u - 1.5) * (1 - np.exp(-np.clip(t - 1.02, 0, None) / 0.15))
    log = tmp_path / "step.csv"
    np.savetxt(log, np.column_stack([t, u, p]), fmt="%.7g", delimiter=",", header="t,u,p",
               comments="")  # fmt: skip
    code = (
        "import sys\nfrom epid.cli import main\n"
        "sys.argv = ['epid', *sys.argv[1:]]\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('pydantic', 'typer._adapters') if m in sys.modules))"
    )
    # a path, a float through its Bounds parser, texts, a list of texts, flags
    args = ["fit-step", str(log), "--json", "--from", "0.5", "--time-col", "t",
            "--col", "u=u", "--unit", "p=MPa", "--no-per-step"]  # fmt: skip
    r = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    assert '"T_p"' in r.stdout
    assert r.stdout.strip().splitlines()[-1] == "[]", r.stdout[-500:]
    # an error still has typer's words (through typer's own route)
    bad = [*args[:2], "--from", "x"]
    r = subprocess.run([sys.executable, "-c", code, *bad], capture_output=True, text=True)
    assert "Invalid value for '--from': 'x' is not a number" in r.stderr


def test_install_leaves_a_coercion_already_built(tmp_path):
    root = typer.main.get_command(app)
    cmd = root.commands["fit-step"]
    ctx = Context(root, info_name="epid")
    built = build_runtime_param(cmd.params[0].type_descriptor)
    cmd.params[0]._runtime_param = built
    try:
        coerce.install(cmd, ctx)
        assert cmd.params[0]._runtime_param is built
        assert all(isinstance(p._runtime_param, coerce.PlainParam) for p in cmd.params[1:])
        assert isinstance(cmd.get_help_option(ctx)._runtime_param, coerce.PlainParam)
    finally:
        for q in cmd.params:
            q._runtime_param = None
