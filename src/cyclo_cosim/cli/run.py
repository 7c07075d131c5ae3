"""``cyclo-cosim run SCENARIO``: run a scenario (.toml, .ssp, .ssd) and write CSV + sidecar."""
import sys


def add_scenario_options(p):
    """Options shared by run, plan, validate and export-ssp."""
    p.add_argument("scenario", help="scenario file (.toml, .ssp or .ssd)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="INST.VAR=VALUE",
                   help="override a parameter/start value (or run.start/stop/step/algorithm)")
    p.add_argument("--swap", dest="swaps", action="append", default=[], metavar="INST=FMU",
                   help="replace an instance's FMU (checked against its connections)")
    p.add_argument("--algorithm", choices=["gauss-seidel", "jacobi"])
    p.add_argument("--start", type=float)
    p.add_argument("--stop", type=float)
    p.add_argument("--step", type=float)


def load(args):
    from .. import scenario
    return scenario.load(args.scenario, sets=args.sets, swaps=args.swaps,
                         algorithm=args.algorithm, start=args.start, stop=args.stop,
                         step=args.step)


def register(sub):
    p = sub.add_parser("run", help="run a scenario; write CSV + JSON sidecar",
                       description=__doc__)
    add_scenario_options(p)
    p.add_argument("-o", "--output", help="result CSV (default: results/<scenario>.csv); the "
                   "sidecar is the same path with .json")
    p.add_argument("--kernel", choices=["auto", "c", "python"], default="auto",
                   help="stepping loop: compiled C (default when gcc works) or Python")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary, no progress bar")
    p.set_defaults(func=run)


def run(args):
    from pathlib import Path

    from .. import results
    from ..master import simulate

    sc = load(args)
    out = Path(args.output) if args.output else Path("results") / f"{sc.path.stem}.csv"
    for w in sc.resolved.warnings:
        print(f"warning: {w}", file=sys.stderr)
    plan = sc.resolved.plan
    if not args.quiet:
        print(f"{sc.path}: {plan.algorithm}, order {' -> '.join(plan.order)}, "
              f"{len(plan.delayed)} one-step delay(s)"
              + (": " + "; ".join(map(str, plan.delayed)) if plan.delayed else ""),
              file=sys.stderr)
    result = simulate(sc.system, progress=not args.quiet and sys.stderr.isatty(),
                      kernel=args.kernel, models=sc.resolved.models)
    csv_path, side = results.write(out, result, sc)
    if result.status == "failed":
        f = result.failure
        print(f"cyclo-cosim run: FMU failure at t={f['time']!r} in instance '{f['instance']}': "
              f"{f['reason']} (partial results: {csv_path}, {side})", file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"{result.status}: {result.steps} steps, {result.data.shape[0]} rows x "
              f"{len(result.columns)} signals in {result.wall_time:.3f} s -> {csv_path}")
    return 0
