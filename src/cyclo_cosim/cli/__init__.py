"""Co-simulation of FMI 2.0/3.0 co-simulation FMUs: run scenarios (TOML, SSP) or single FMUs,
build FMUs from symbolic models, compare results, sweep parameters, and run the multimodal
cyclocopter mission with its report.

Quick start: `cyclo-cosim mission` runs the bundled drive-fly-swim mission and prints where the
CSV, report and plots are; `cyclo-cosim run MODEL.fmu --stop 2` runs one FMU;
`cyclo-cosim where` shows which project (models, scenarios, FMUs, golden references) is used.
Each command has its own --help.
"""
import argparse
import importlib
import sys

from ..errors import CosimError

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
    "tune",
    "sensitivity",
    "robustness",
    "golden",
    "study",
    "compare_runs",
    "init",
    "where",
]

EPILOG = """\
project: the models (models_src/), scenarios (scenarios/), FMUs (fmus/) and golden references
(tests/golden/) come from --project DIR or $CYCLO_COSIM_ROOT, else from the source checkout the
tool runs from, else from the default project bundled with the package (its FMUs are built into
~/.cache/cyclo-cosim). Exit codes: 0 ok, 1 a run or a check failed, 2 bad input, 130 Ctrl-C.
"""


def _common_options(p, top):
    """Options every command takes, before or after its name. On sub-commands the defaults are
    SUPPRESS, so that a value given before the command name is not overwritten."""
    d = (lambda v: v) if top else (lambda v: argparse.SUPPRESS)
    p.add_argument("--project", metavar="DIR", default=d(None),
                   help="project directory (models_src/, scenarios/, fmus/, tests/golden/); "
                   "default: $CYCLO_COSIM_ROOT, the checkout, or the bundled project")
    p.add_argument("--log-level", choices=["debug", "info", "warning", "error"],
                   default=d(None), help="messages shown on stderr (default: warning; -v info, "
                   "-vv debug)")
    p.add_argument("-v", "--verbose", action="count", default=d(0),
                   help="more messages (repeat for debug)")
    if not any("-q" in a.option_strings for a in p._actions):
        p.add_argument("-q", "--quiet", action="count", default=d(0),
                       help="errors only")


def make_parser():
    from .. import __version__

    parser = argparse.ArgumentParser(prog="cyclo-cosim", description=__doc__, epilog=EPILOG,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"cyclo-cosim {__version__}")
    _common_options(parser, top=True)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    for p in sub.choices.values():
        _common_options(p, top=False)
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

    from .. import log, paths

    args = make_parser().parse_args(argv)
    log.setup(log.level_from(args.log_level, args.verbose, args.quiet))
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        if args.project:
            paths.use(args.project)
        problems = paths.project().problems()
        if problems:
            from ..errors import ProjectError
            raise ProjectError("; ".join(problems) + (" (--project)" if args.project else
                                                       f" (${paths.ENV_ROOT})"))
        return args.func(args) or 0
    except CosimError as err:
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
