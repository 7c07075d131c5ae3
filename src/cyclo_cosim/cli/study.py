"""``cyclo-cosim study SCENARIO -o DIR``: PID vs NMPC on one scenario.

Runs SCENARIO as written (instance ``ctrl_aerial`` = the PID) and with
``--swap ctrl_aerial=NMPC_FMU`` (default fmus/fmi2/nmpc_aerial.fmu, built if missing or stale),
plus a step segment (2 m steps in x and z from hover at 5 m, the scenario's aerial, mixer and
ctrl_aerial FMUs without the FSM) with each controller, then writes DIR/pid.csv, DIR/nmpc.csv
(+ sidecars), DIR/comparison.md, DIR/comparison.csv, DIR/tracking_xyz.png (x, y, z and the
tracking error against time, both controllers and the reference), DIR/errors_xyz.png (per-axis
error panels), DIR/path3d.png (3-D overlay of the paths), DIR/steps.png and
DIR/steps/*.csv. Metric definitions: ``cyclo_cosim.study``; results: docs/nmpc.md. Example:

    cyclo-cosim study scenarios/aerial_pid_vs_nmpc.toml -o results/study
    cyclo-cosim study scenarios/aerial_pid_vs_nmpc.toml --ideal -o results/study_ideal

``--ideal`` adds both controllers on the paper's ideal plant model (the plants' parameter
``ideal`` = 1, the printed eqs. 3-5; docs/plants.md): columns PID, PID ideal, NMPC, NMPC ideal.
"""


def register(sub):
    p = sub.add_parser("study", help="PID vs NMPC comparison on a scenario", description=__doc__)
    p.add_argument("scenario", help="scenario file with an instance 'ctrl_aerial'")
    p.add_argument("-o", "--output", default="results/study", metavar="DIR",
                   help="output directory (default: results/study)")
    p.add_argument("--nmpc", metavar="FMU", help="NMPC FMU to swap in (default: "
                   "fmus/fmi2/nmpc_aerial.fmu)")
    p.add_argument("--ideal", action="store_true", help="also run both controllers on the "
                   "paper's ideal plant model (plants' ideal = 1: printed eqs. 3-5) and print "
                   "ideal vs realistic side by side")
    p.set_defaults(func=run)


def run(args):
    from pathlib import Path

    from ..errors import CliError
    from ..study import _markdown, run_study
    if not Path(args.scenario).exists():
        raise CliError(f"{args.scenario}: no such scenario file")
    try:
        table = run_study(args.scenario, args.output, args.nmpc, ideal=args.ideal)
    except RuntimeError as err:
        raise CliError(str(err)) from None
    print(_markdown(table))
    print(f"\nwritten to {args.output}/ (comparison.md, comparison.csv, tracking_xyz.png, "
          "errors_xyz.png, path3d.png, steps.png, pid.csv, nmpc.csv, steps/)")
    return 0
