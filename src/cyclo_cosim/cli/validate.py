"""``cyclo-cosim validate SCENARIO``: every check of ``run`` (and fmpy's FMU validation),
without instantiating anything or writing files."""


def register(sub):
    from .run import add_scenario_options
    p = sub.add_parser("validate", help="check a scenario and its FMUs without running",
                       description=__doc__)
    add_scenario_options(p)
    p.set_defaults(func=run)


def run(args):
    from .run import load

    # Everything is checked while the scenario resolves (master.fmu_check: zip entries, size,
    # platform binary and its exported functions, GUID, fmpy's validation): run does the same.
    sc = load(args)
    r = sc.resolved
    from pathlib import Path

    from ..results import files as results
    # the disk check `run` makes for its default output (the memory check is the master's)
    results.check_capacity(r, Path("results") / f"{sc.path.stem}.csv",
                           warn=lambda m: print(f"warning: {m}"))
    for w in r.warnings:
        print(f"warning: {w}")
    print(f"{sc.path}: ok: {len(r.models)} instances, {len(sc.system.connections)} "
          f"connections, {len(r.record)} recorded signals, {r.nsteps} steps of "
          f"{sc.system.step!r} s, {r.plan.algorithm} ({len(r.plan.delayed)} one-step delays)")
    return 0
