"""``cyclo-cosim study SCENARIO -o DIR``: PID vs NMPC on one scenario.

Runs SCENARIO as written (instance ``ctrl_aerial`` = the PID) and with
``--swap ctrl_aerial=NMPC_FMU`` (default fmus/fmi2/nmpc_aerial.fmu, built if missing or stale),
plus a step segment (2 m steps in x and z from hover at 5 m, the scenario's aerial, mixer and
ctrl_aerial FMUs without the FSM) with each controller, then writes DIR/pid.csv, DIR/nmpc.csv
(+ sidecars), DIR/comparison.md, DIR/comparison.csv, DIR/tracking_xyz.png (x, y, z and the
tracking error against time, both controllers and the reference), DIR/errors_xyz.png (per-axis
error panels), DIR/path3d.png (3-D overlay of the paths), DIR/steps.png and
DIR/steps/*.csv, DIR/aerial_xyz.png (the aerial segment's x, y, z with per-axis error panels)
and, for a scenario that runs the whole mission, DIR/mission.md + mission.csv (pass criteria,
per-mode time, energy, RMSE of both runs). Metric definitions: ``cyclo_cosim.vehicle.study``; results:
docs/nmpc.md, docs/controllers.md. Examples:

    cyclo-cosim study scenarios/aerial_pid_vs_nmpc.toml -o results/study
    cyclo-cosim study scenarios/aerial_pid_vs_nmpc.toml --ideal -o results/study_ideal
    cyclo-cosim study scenarios/aerial_aggressive.toml -o results/study_aggressive
    cyclo-cosim study scenarios/mission.toml -o results/study_mission

``--ideal`` adds both controllers on the paper's ideal plant model (the plants' parameter
``ideal`` = 1, the printed eqs. 3-5; docs/plants.md): columns PID, PID ideal, NMPC, NMPC ideal.

``--tradeoff`` runs, instead, the trade-off study (``cyclo_cosim.vehicle.tradeoff``): a sweep
of PID gains and one of NMPC weights (default 3 x 3 each, ``--pid-param`` / ``--nmpc-param``
in the sweep's INST.VAR=V1,V2,... syntax replace them), every run stopped at ``--stop``
(default 70 s: take-off, climb and cruise), scored by tracking RMSE and rotor energy while the
aerial controller is engaged; writes DIR/pid/, DIR/nmpc/ (the sweeps), DIR/tradeoff.csv,
DIR/tradeoff.md (each controller's runs and Pareto front) and DIR/tradeoff.png:

    cyclo-cosim study scenarios/aerial_pid_vs_nmpc.toml --tradeoff -o results/tradeoff
"""


def register(sub):
    p = sub.add_parser("study", help="PID vs NMPC comparison on a scenario", description=__doc__)
    p.add_argument("scenario", help="scenario file with an instance 'ctrl_aerial'")
    p.add_argument("-o", "--output", metavar="DIR",
                   help="output directory (default: results/study; --tradeoff: results/tradeoff)")
    p.add_argument("--nmpc", metavar="FMU", help="NMPC FMU to swap in (default: "
                   "fmus/fmi2/nmpc_aerial.fmu)")
    p.add_argument("--ideal", action="store_true", help="also run both controllers on the "
                   "paper's ideal plant model (plants' ideal = 1: printed eqs. 3-5) and print "
                   "ideal vs realistic side by side")
    p.add_argument("--tradeoff", action="store_true", help="instead: sweep PID gains and NMPC "
                   "weights, tracking RMSE vs rotor energy, each controller's Pareto front")
    p.add_argument("--pid-param", action="append", metavar="INST.VAR=V1,V2,...",
                   help="--tradeoff: PID sweep parameter (repeatable; default "
                   "ctrl_aerial.kp_xy x ctrl_aerial.kd_xy, 3 x 3)")
    p.add_argument("--nmpc-param", action="append", metavar="INST.VAR=V1,V2,...",
                   help="--tradeoff: NMPC sweep parameter (repeatable; default "
                   "ctrl_aerial.w_pos_xy x ctrl_aerial.w_thrust, 3 x 3)")
    from .scenario_options import add_scenario_options
    add_scenario_options(p, what="every run of the study (--tradeoff: --stop defaults to 70 s)")
    p.add_argument("--no-view", action="store_true", help="skip the HTML view (DIR/view.html)")
    p.add_argument("--workers", type=int, default=2, help="--tradeoff: Dask worker processes "
                   "(default 2)")
    p.set_defaults(func=run)


def run(args):
    from pathlib import Path

    from ..errors import CliError
    from ..vehicle.study import _markdown, run_study
    from .scenario_options import locate_scenario
    locate_scenario(args)  # a scenario of the project in use by its relative name
    if args.output is None:
        args.output = "results/tradeoff" if args.tradeoff else "results/study"
    if args.tradeoff:
        return _tradeoff(args)
    if args.pid_param or args.nmpc_param:
        raise CliError("--pid-param and --nmpc-param belong to --tradeoff")
    from .scenario_options import overrides
    try:
        table = run_study(args.scenario, args.output, args.nmpc, ideal=args.ideal,
                          overrides=overrides(args))
    except RuntimeError as err:
        raise CliError(str(err)) from None
    print(_markdown(table))
    extra = ", mission.md, mission.csv" if (Path(args.output) / "mission.md").exists() else ""
    print(f"\nwritten to {args.output}/ (comparison.md, comparison.csv, tracking_xyz.png, "
          f"errors_xyz.png, aerial_xyz.png, path3d.png, steps.png, pid.csv, nmpc.csv, "
          f"steps/{extra})")
    if not args.no_view:
        from .view import view_beside
        out = Path(args.output)
        page = view_beside([out / "pid.csv", out / "nmpc.csv"], out / "view.html", diff=True)
        print(f"view       {page}")
    return 0


def _tradeoff(args):
    from pathlib import Path

    from .. import paths
    from ..vehicle import tradeoff as T
    from ..errors import CliError
    from .scenario_options import overrides
    if args.ideal:
        raise CliError("--ideal and --tradeoff: give one of them")
    stop = T.STOP if args.stop is None else args.stop
    nmpc = Path(args.nmpc or paths.fmu_path("nmpc_aerial", 2))
    try:
        table = T.run_tradeoff(args.scenario, args.output, nmpc.resolve(),
                               tuple(args.pid_param or T.PID_GRID),
                               tuple(args.nmpc_param or T.NMPC_GRID), stop, args.workers,
                               overrides=overrides(args))
    except (RuntimeError, ValueError) as err:
        raise CliError(str(err)) from None
    print(T.markdown(table, args.scenario, stop))
    print(f"written to {args.output}/ (tradeoff.md, tradeoff.csv, tradeoff.png, pid/, nmpc/)")
    return 0
