"""The README stays true: its set-up commands, and every command and flag it names exist."""

import re
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from epid.cli.app import app

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()
runner = CliRunner()
COMMANDS = typer.main.get_command(app).commands  # name -> click.Command


def _help(cmd: str) -> str:
    r = runner.invoke(app, [cmd, "--help"], terminal_width=200)
    assert r.exit_code == 0, r.output
    return r.output


def _options(cmd: str, sub: str | None = None) -> set[str]:
    """Every long option of a command, as click knows them (--pil/--no-pil gives both).

    A group (``epid simulate``) has its sub-commands' options: those of ``sub`` when it is
    one of them, else all of them together.
    """
    command = COMMANDS[cmd]
    subs = getattr(command, "commands", {})
    if subs:
        chosen = [subs[sub]] if sub in subs else list(subs.values())
        return set().union(*(_params(c) for c in chosen))
    return _params(command)


def _params(command) -> set[str]:
    names = set()
    for p in command.params:
        names.update(o for o in (*p.opts, *p.secondary_opts) if o.startswith("--"))
    return names - {"--help"}


def _code_lines() -> list[str]:
    blocks = re.findall(r"```sh\n(.*?)```", README, flags=re.S)
    return [ln.split("#")[0].strip() for b in blocks for ln in b.splitlines() if ln.strip()]


def test_the_two_setup_commands_come_first():
    lines = _code_lines()
    assert lines[:2] == ["pip install . && epid demo", "pip install -e '.[test]' && pytest"]
    assert README.index("epid demo") < README.index("## From the rig")


def test_every_command_line_in_the_readme_parses():
    seen = set()
    for line in _code_lines():
        for part in line.split("&&"):
            tokens = part.split()
            if not tokens or tokens[0] != "epid":
                continue
            cmd = tokens[1]
            assert cmd in COMMANDS, f"README names 'epid {cmd}', which does not exist"
            seen.add(cmd)
            subs = getattr(COMMANDS[cmd], "commands", {})
            if subs:
                assert len(tokens) > 2 and tokens[2] in subs, f"'epid {cmd}' needs one of {subs}"
            opts = _options(cmd, tokens[2] if subs else None)
            for tok in tokens[2:]:
                if tok.startswith("--"):
                    assert tok.split("=")[0] in opts, f"'epid {cmd}' has no option {tok}"
    assert seen >= {"demo", "run", "fit-step", "calibrate", "hysteresis", "breakaway"}


def test_command_reference_matches_the_help():
    rows = re.findall(r"^\| `epid ([a-z-]+)[^`]*` \| [^|]+ \| (.+) \|$", README, flags=re.M)
    listed = {
        cmd: set(re.findall(r"`(--[A-Za-z0-9-]+)(?:/(--[a-z-]+))?`", opts)) for cmd, opts in rows
    }
    assert set(listed) == set(COMMANDS), "the reference table must list every command"
    for cmd, pairs in listed.items():
        named = {o for pair in pairs for o in pair if o}
        assert named == _options(cmd), (
            f"epid {cmd}: README {sorted(named)} vs help {sorted(_options(cmd))}"
        )


@pytest.mark.parametrize("cmd", sorted(COMMANDS))
def test_every_help_shows_an_example(cmd):
    assert re.search(rf"Example: epid {re.escape(cmd)}\b", _help(cmd))
