"""The scenario options, declared once for every command that runs a scenario.

``run`` (and ``plan``, ``validate``, ``export-ssp``), ``mission``, ``sweep``, ``sensitivity``
and ``robustness`` take the same ``--set``, ``--unset``, ``--swap``, ``--map``, ``--params``,
``--start``, ``--stop`` and ``--step``, with the same help, so a hint that one command prints
("map ... with --map", "--unset ...") works in all of them. Not a command itself (it is not in
cli.COMMANDS).
"""


def add_scenario_options(p, *, times=True, what="the scenario"):
    """Add the options to parser ``p``; ``times=False`` leaves out --start/--stop/--step for a
    command that declares its own."""
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="INST.VAR=VALUE",
                   help=f"override a parameter/start value of {what}, or run.start/stop/step/"
                   "algorithm; VALUE is TOML if it parses (1.5, true, \"text\"), else a plain "
                   "string")
    p.add_argument("--unset", dest="unsets", action="append", default=[], metavar="INST.VAR",
                   help="drop a parameter value the scenario sets (the FMU's own start value "
                   "applies), e.g. for a swapped-in FMU without that parameter")
    p.add_argument("--swap", dest="swaps", action="append", default=[], metavar="INST=FMU",
                   help="replace an instance's FMU (checked against its connections and set "
                   "parameters)")
    p.add_argument("--map", dest="maps", action="append", default=[],
                   metavar="INST.THEIRS=OURS", help="use the FMU variable THEIRS of instance "
                   "INST under the scenario's name OURS (for an FMU from another tool; with "
                   "--swap it maps the new FMU's names)")
    p.add_argument("--params", dest="params_files", action="append", default=[],
                   metavar="FILE.toml", help="parameter values from a TOML file of "
                   "INST.VAR = value lines (or [INST] tables), applied as --set before the "
                   "--set options (a tuner writes such files)")
    if times:
        p.add_argument("--start", type=float, help="start time (s)")
        p.add_argument("--stop", type=float, help="stop time (s)")
        p.add_argument("--step", type=float, help="communication step (s)")


def overrides(args) -> dict:
    """Keyword arguments of ``scenario.loader.load`` from the options (--params files read
    here, their values before the --set options, so a --set wins)."""
    from ..scenario.overrides import read_params
    sets = [item for f in getattr(args, "params_files", ()) for item in read_params(f)]
    return dict(sets=sets + list(args.sets), unsets=list(getattr(args, "unsets", ())),
                swaps=list(args.swaps), maps=list(getattr(args, "maps", ())),
                start=getattr(args, "start", None), stop=getattr(args, "stop", None),
                step=getattr(args, "step", None))


def locate_scenario(args) -> None:
    """``args.scenario`` read against the project in use when it is not in the working
    directory (``scenario.loader.locate``; the note goes to stderr), for commands that use the
    path before the scenario loader does (a sweep file, a directory to analyse)."""
    import sys
    from pathlib import Path

    from ..scenario.loader import locate
    if Path(args.scenario).exists():
        return
    path, note = locate(args.scenario)
    if note:
        print(f"warning: {note}", file=sys.stderr)
    args.scenario = str(path)
