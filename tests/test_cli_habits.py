"""Typing habits (issue 22): a mistyped command or option gets the closest name in one
usage line (exit 2), and the root's -q / -v are taken after the command too."""

import json

import pytest
from typer.testing import CliRunner

from epid.cli.app import app
from epid.cli.group import lift_root_flags

runner = CliRunner()


@pytest.mark.parametrize(
    "args, line",
    [
        (["fit-stpe"], "no command 'fit-stpe'; did you mean 'fit-step'?"),
        (["tune", "--loded"], "tune: no option '--loded'; did you mean '--loaded'?"),
        (["simulate", "squre"], "simulate: no experiment 'squre'; did you mean 'square'?"),
        (
            ["simulate", "square", "--duraton", "3"],
            "simulate square: no option '--duraton'; did you mean '--duration'?",
        ),
        (["--verbos", "tune"], "no option '--verbos'; did you mean '--verbose'?"),
    ],
)
def test_a_typo_gets_the_closest_name_in_one_usage_line(args, line):
    r = runner.invoke(app, args, prog_name="epid")
    assert r.exit_code == 2, r.output
    assert r.stderr == f"epid: error: {line}\n"
    assert r.stdout == ""


def test_a_name_far_from_every_command_lists_them():
    r = runner.invoke(app, ["xyzzy"], prog_name="epid")
    assert r.exit_code == 2
    assert r.stderr.startswith("epid: error: no command 'xyzzy'; choose one of: demo, run,")
    assert r.stderr.endswith("(see 'epid --help')\n") and r.stderr.count("\n") == 1


def test_an_option_far_from_every_option_has_no_guess():
    r = runner.invoke(app, ["tune", "--col"], prog_name="epid")
    assert r.exit_code == 2
    assert r.stderr == "epid: error: tune: no option '--col' (see 'epid tune --help')\n"


def test_a_typo_under_json_is_one_json_object():
    r = runner.invoke(app, ["tune", "--loded", "--json"], prog_name="epid")
    assert r.exit_code == 2
    assert json.loads(r.stdout) == {
        "error": "tune: no option '--loded'; did you mean '--loaded'?",
        "exit_code": 2,
    }


def test_quiet_after_the_command_is_quiet(tmp_path):
    plain = runner.invoke(app, ["tune"], prog_name="epid")
    before = runner.invoke(app, ["-q", "tune"], prog_name="epid")
    after = runner.invoke(app, ["tune", "-q"], prog_name="epid")
    long_after = runner.invoke(app, ["tune", "--quiet"], prog_name="epid")
    assert plain.exit_code == before.exit_code == after.exit_code == long_after.exit_code == 0
    assert "project:" in plain.stderr  # the note -q hides
    assert before.stderr == after.stderr == long_after.stderr == ""
    assert before.stdout == after.stdout == plain.stdout


def test_verbose_after_the_command_is_verbose():
    before = runner.invoke(app, ["-v", "tune", "--loaded"], prog_name="epid")
    after = runner.invoke(app, ["tune", "--loaded", "-v"], prog_name="epid")
    assert before.exit_code == after.exit_code == 0
    assert (after.stdout, after.stderr) == (before.stdout, before.stderr)


@pytest.mark.parametrize(
    "args, lifted",
    [
        (["tune", "-q"], ["-q", "tune"]),
        (["simulate", "square", "--verbose"], ["--verbose", "simulate", "square"]),
        (["-q", "tune"], ["-q", "tune"]),  # already before it
        (["tune", "--no-color"], ["--no-color", "tune"]),
        # the value of an option stays its value, and after -- nothing is an option
        (["fit-step", "--col", "-q", "x.csv"], ["fit-step", "--col", "-q", "x.csv"]),
        (["fit-step", "--", "-q"], ["fit-step", "--", "-q"]),
    ],
)
def test_lift_root_flags_moves_only_the_roots_flags(args, lifted):
    from typer.main import get_command

    assert lift_root_flags(get_command(app), args) == lifted
