"""``cyclo-cosim validate SCENARIO``: every check of ``run`` (and fmpy's FMU validation),
without instantiating anything or writing files.

``--resolved`` prints the scenario as it resolved (its ``extends`` chain merged, --set/--swap
applied) as TOML on stdout, runnable as its own file from the scenario's directory; the "ok"
line and warnings go to stderr then, so that ``> flat.toml`` keeps only TOML."""
import sys


def register(sub):
    from .run import add_scenario_options
    p = sub.add_parser("validate", help="check a scenario and its FMUs without running",
                       description=__doc__)
    add_scenario_options(p)
    p.add_argument("--resolved", action="store_true",
                   help="print the resolved scenario (extends merged, overrides applied) as "
                   "TOML")
    p.set_defaults(func=run)


def run(args):
    from .run import load

    # Everything is checked while the scenario resolves (master.fmu_check: zip entries, size,
    # platform binary and its exported functions, GUID, fmpy's validation): run does the same.
    sc = load(args)
    r = sc.resolved
    from pathlib import Path

    from ..results import files as results
    say = (lambda m: print(m, file=sys.stderr)) if args.resolved else print
    # the disk check `run` makes for its default output (the memory check is the master's)
    results.check_capacity(r, Path("results") / f"{sc.path.stem}.csv",
                           warn=lambda m: say(f"warning: {m}"))
    for w in r.warnings:
        say(f"warning: {w}")
    if args.resolved:
        from ..scenario import extends
        print(extends.as_toml(sc.data, extends.chain(sc.path), sc.name), end="")
    say(f"{sc.path}: ok: {len(r.models)} instances, {len(sc.system.connections)} "
        f"connections, {len(r.record)} recorded signals, {r.nsteps} steps of "
        f"{sc.system.step!r} s, {r.plan.algorithm} ({len(r.plan.delayed)} one-step delays)")
    return 0
