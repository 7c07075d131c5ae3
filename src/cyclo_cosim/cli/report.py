"""``cyclo-cosim report RESULT.csv [-o DIR]``: per-phase tables (Markdown + CSV) and PNG plots;
``cyclo-cosim report RESULT.csv --step SIGNAL:REF [--effort U]``: step-response report of any
result.

With ``--step`` (repeatable; REF a column or a number) the report is generic: per reference step
the overshoot, 10-90 % rise, 2 % settling time, final error, RMSE and the effort of each
``--effort`` signal, in DIR/report.md + DIR/steps.csv, with a plot per signal
(``cyclo_cosim.results.steps``). Without it, the mission report: the CSV must hold the mission columns of docs/mission.md (time, fsm.mode, bus.x/y/z,
fsm.x_ref/y_ref/z_ref; phase, attitude and actuator columns are used when present). With
``--criteria`` the mission's pass criteria are checked too (exit 1 if any fails).
"""


def register(sub):
    p = sub.add_parser("report", help="per-phase metrics (Markdown + CSV) and plots of a result",
                       description=__doc__)
    p.add_argument("result", help="result CSV (from `cyclo-cosim run` or `mission`)")
    p.add_argument("-o", "--output", help="output directory (default: RESULT_report/ beside "
                   "the CSV)")
    p.add_argument("--criteria", action="store_true", help="also check the mission's pass "
                   "criteria (docs/mission.md)")
    p.add_argument("--no-plots", action="store_true", help="tables only")
    p.add_argument("--step", action="append", default=[], metavar="SIGNAL:REF",
                   help="generic step report of SIGNAL against REF (a column or a number); "
                        "repeatable")
    p.add_argument("--effort", action="append", default=[], metavar="SIGNAL",
                   help="with --step: control signal whose effort (integral u^2 dt) is "
                        "reported; repeatable")
    p.set_defaults(func=run)


def run(args):
    from pathlib import Path

    from ..results.files import read_csv
    from ..vehicle.report import load_result, make_report

    res = Path(args.result)
    out = Path(args.output) if args.output else res.with_name(f"{res.stem}_report")
    if args.step:
        from ..results import steps
        from ..errors import CliError
        if args.criteria:
            raise CliError("--criteria is the mission's; it does not combine with --step")
        specs = [steps.StepSpec.parse(s) for s in args.step]
        paths = steps.write_step_report(read_csv(res), specs, out, args.effort, str(res),
                                        not args.no_plots)
        for name, p in paths.items() if not getattr(args, "quiet", 0) else ():
            print(f"{name:10s} {p}")
        return 0
    if args.effort:
        from ..errors import CliError
        raise CliError("--effort needs --step SIGNAL:REF")
    df, cols = load_result(args.result)
    paths, checks = make_report(df, cols, out, res, args.criteria, not args.no_plots)
    for name, p in paths.items() if not getattr(args, "quiet", 0) else ():  # -q: verdict only
        print(f"{name:10s} {p}")
    if checks is not None:
        ok = bool(checks["passed"].all())
        print(f"criteria   {'PASS' if ok else 'FAIL'}")
        return 0 if ok else 1
    return 0
