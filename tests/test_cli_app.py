"""epid.cli.app: the command line builds only the module of the command it runs
(``app_for``), and each command's help and behaviour are those of the whole app."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

import epid.cli.app as cli_app
from epid.cli.app import COMMANDS, app, app_for, make_app

runner = CliRunner()
CLI = Path(cli_app.__file__).parent


def _names(a: typer.Typer) -> list[str]:
    return [typer.main.get_command_name(c.callback.__name__) if c.name is None else c.name
            for c in a.registered_commands] + [g.name for g in a.registered_groups]  # fmt: skip


def test_commands_names_what_each_module_registers():
    modules = sorted(p.stem for p in CLI.glob("cmd_*.py"))
    assert sorted(COMMANDS) == modules  # every command module, once
    for module, names in COMMANDS.items():
        assert sorted(_names(make_app((module,)))) == sorted(names), module
    every = [n for names in COMMANDS.values() for n in names]
    assert sorted(_names(app)) == sorted(every)


@pytest.mark.parametrize(
    "args,modules",
    [
        (["fit-step", "log.csv"], ["cmd_identify"]),
        (["-q", "-v", "breakaway", "--help"], ["cmd_friction"]),
        (["simulate", "step"], ["cmd_simulate"]),
        (["export-c"], ["cmd_export"]),
        ([], list(COMMANDS)),
        (["--help", "fit-step"], list(COMMANDS)),
        (["--version"], list(COMMANDS)),
        (["no-such-command"], list(COMMANDS)),
        (["--", "fit-step"], list(COMMANDS)),
    ],
)
def test_app_for_builds_the_module_of_the_command(args, modules):
    want = [n for m in modules for n in COMMANDS[m]]
    assert sorted(_names(app_for(args))) == sorted(want)


def test_shell_completion_gets_every_command(monkeypatch):
    monkeypatch.setenv("_EPID_COMPLETE", "complete_bash")
    assert len(_names(app_for(["fit-step"]))) == sum(map(len, COMMANDS.values()))


def _helps():
    root = typer.main.get_command(app)
    out = []
    for name, cmd in root.commands.items():
        out.append([name])
        for sub in getattr(cmd, "commands", {}):
            out.append([name, sub])
    return out


@pytest.mark.parametrize("path", _helps(), ids=" ".join)
def test_each_commands_help_is_the_whole_apps(path):
    args = [*path, "--help"]
    whole = runner.invoke(app, args, prog_name="epid")
    alone = runner.invoke(app_for(args), args, prog_name="epid")
    assert whole.exit_code == alone.exit_code == 0
    assert alone.output == whole.output


def test_errors_are_the_whole_apps(tmp_path):
    for args in (["fit-step", str(tmp_path / "none.csv")], ["fit-step", "--from", "x"],
                 ["tune", "--no-such-option"], ["simulate", "no-such-experiment"]):  # fmt: skip
        whole = runner.invoke(app, args, prog_name="epid")
        alone = runner.invoke(app_for(args), args, prog_name="epid")
        assert (alone.exit_code, alone.output) == (whole.exit_code, whole.output), args


def test_fit_step_imports_no_other_command_module(tmp_path):
    """issue 11, speed: the other six modules and their 150 options cost 0.018 s CPU."""
    code = (
        "import sys\nfrom epid.cli import main\nsys.argv = ['epid', 'fit-step', 'none.csv']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in sys.modules if m.startswith('epid.cli.cmd_')))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert "does not exist" in r.stderr  # it ran fit-step
    assert r.stdout.strip().splitlines()[-1] == "['epid.cli.cmd_identify']"
