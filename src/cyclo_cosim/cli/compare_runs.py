"""``cyclo-cosim compare-runs A.csv B.csv ... --step SIGNAL:REF [--effort U] [-o DIR]``: compare
runs of one scenario (e.g. two controllers) side by side.

Writes DIR/comparison.md and DIR/comparison.csv (one column per run: overshoot, rise and 2 %
settling time of every reference step of each --step signal, RMSE and max |error| of signal -
reference, effort = integral of u^2 dt and max |u| of each --effort signal) and an overlay plot
per signal (DIR/overlay_SIGNAL.png; also for each --signals entry). Every file must have every
named column; REF is a column or a number. Default DIR: results/compare_runs.
Metric definitions: ``cyclo_cosim.results.steps`` / ``results.metrics``.
"""


def register(sub):
    p = sub.add_parser("compare-runs", help="metrics table + overlay plots of several runs",
                       description=__doc__)
    p.add_argument("results", nargs="+", metavar="RESULT.csv")
    p.add_argument("--step", action="append", default=[], metavar="SIGNAL:REF",
                   help="signal and its reference (column or number); repeatable, at least one")
    p.add_argument("--effort", action="append", default=[], metavar="SIGNAL",
                   help="control signal for effort (integral u^2 dt); repeatable")
    p.add_argument("--signals", action="append", default=[], metavar="SIGNAL",
                   help="further signals to overlay; repeatable")
    p.add_argument("--labels", help="comma-separated run labels (default: file names)")
    p.add_argument("-o", "--output", default="results/compare_runs", metavar="DIR")
    p.add_argument("--no-plots", action="store_true", help="tables only")
    p.set_defaults(func=run)


def run(args):
    from pathlib import Path

    from ..results import steps
    from ..errors import CliError
    from ..results.files import read_csv
    if not args.step:
        raise CliError("compare-runs: give at least one --step SIGNAL:REF")
    specs = [steps.StepSpec.parse(s) for s in args.step]
    labels = args.labels.split(",") if args.labels else [Path(r).stem for r in args.results]
    if len(labels) != len(args.results) or len(set(labels)) != len(labels):
        raise CliError(f"compare-runs: {len(args.results)} results need as many distinct "
                       f"labels (got {', '.join(labels)}; use --labels)")
    frames = {lab: read_csv(r) for lab, r in zip(labels, args.results)}
    table, paths = steps.compare_runs(frames, specs, args.output, args.effort, args.signals,
                                      not args.no_plots)
    if not getattr(args, "quiet", 0):  # -q: the files only
        print(steps.md_table(table, index=True))
        for name, p in paths.items():
            print(f"{name:10s} {p}")
    return 0
