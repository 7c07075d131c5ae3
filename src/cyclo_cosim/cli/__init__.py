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


class Terminated(BaseException):
    """SIGTERM, raised where Python next runs: every ``finally`` (FMU teardown, removal of the
    unpacked FMUs, temporary output files) runs as for Ctrl-C. Not an Exception, so no
    ``except Exception`` swallows it."""


def _raise_terminated(signum, frame):
    raise Terminated()


def main(argv=None):
    import signal
    import threading

    args = make_parser().parse_args(argv)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        return args.func(args) or 0
    except CliError as err:
        print(f"cyclo-cosim {args.command}: error: {err}", file=sys.stderr)
        return getattr(err, "exit_code", 2)  # 2 bad input; 3 results could not be written
    except (KeyboardInterrupt, Terminated) as err:
        code = 130 if isinstance(err, KeyboardInterrupt) else 128 + signal.SIGTERM
        if argv is None:  # the program itself, not a caller in Python: leave at once
            _exit_interrupted(code)
        return code


def _exit_interrupted(code):
    """Exit now after Ctrl-C/SIGTERM: the run's teardown (FMUs freed, unpacked files and
    temporary outputs removed) has run in its ``finally`` blocks; what is skipped is only the
    interpreter's module teardown, 0.2-0.4 s with pandas and fmpy loaded. atexit handlers
    still run and the streams are flushed."""
    import atexit
    import os

    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:
            pass
    os._exit(code)
