"""The ``cyclo-cosim`` command: one sub-command per module in this package."""
import argparse
import importlib
import sys

from ..errors import CliError

# Each module defines register(subparsers); its parser sets func(args) -> exit code.
COMMANDS = [
    "build",
    "run",
    "plan",
    "validate",
    "inspect",
    "export_ssp",
    "compare",
    "report",
    "mission",
    "sweep",
    "golden",
    "study",
    "compare_runs",
    "init",
]


def make_parser():
    parser = argparse.ArgumentParser(prog="cyclo-cosim", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv=None):
    args = make_parser().parse_args(argv)
    try:
        return args.func(args) or 0
    except CliError as err:
        print(f"cyclo-cosim {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
