"""``cyclo-cosim --version`` and ``--help`` import no command module (pandas, numpy, fmpy,
the master: 1 s and 80 MB before); a command imports only its own module. The summaries
``--help`` lists without importing the commands are the ones the commands register."""
import argparse
import json
import subprocess
import sys

import pytest

from cyclo_cosim import cli

HEAVY = ("pandas", "numpy", "fmpy", "distributed", "cyclo_cosim.master", "matplotlib")


def subparsers(parser):
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))


def test_the_summaries_are_the_commands_own():
    full = {a.dest: a.help for a in subparsers(cli.make_parser())._choices_actions}
    assert full == {n.replace("_", "-"): h for n, h in cli.SUMMARY.items()}
    assert list(cli.SUMMARY) == cli.COMMANDS


def imported_after(argv):
    code = ("import sys, json\nfrom cyclo_cosim.cli import main\n"
            f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
            "print(json.dumps(sorted(sys.modules)))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    return set(json.loads(proc.stdout.splitlines()[-1]))


@pytest.mark.parametrize("argv", [["--version"], ["--help"], ["init", "--help"]])
def test_version_and_help_import_nothing_heavy(argv):
    mods = imported_after(argv)
    assert not [m for m in mods if m.split(".")[0] in HEAVY or m in HEAVY
                or m.startswith("cyclo_cosim.master")], argv
    commands = {m.rsplit(".", 1)[1] for m in mods if m.startswith("cyclo_cosim.cli.")}
    assert commands <= {"init", "interrupts"}


@pytest.mark.parametrize("argv, command", [
    (["-v", "where"], "where"), (["--log-level", "info", "where"], "where"),
    (["--project", "where", "where"], "where"), (["--log-lev", "info", "where"], None),
    (["--help"], None), (["nope"], None), (["export-ssp", "x"], "export_ssp"),
])
def test_the_command_is_found_in_argv(argv, command):
    assert cli.command_in(argv) == command  # an abbreviated option: not seen, see below


def test_an_abbreviated_option_still_finds_its_command(capsys):
    assert cli.main(["--log-lev", "info", "where"]) == 0
    assert "project" in capsys.readouterr().out.lower()
