"""``cyclo-cosim export-ssp SCENARIO OUT.ssp``: SystemStructure.ssd + the FMUs, as SSP 1.0."""


def register(sub):
    from .run import add_scenario_options
    p = sub.add_parser("export-ssp", help="write a scenario as an SSP archive",
                       description=__doc__)
    add_scenario_options(p)
    p.add_argument("output", help="the .ssp file to write")
    p.set_defaults(func=run)


def run(args):
    from .. import ssp
    from .run import load
    sc = load(args)
    out = ssp.export(sc, args.output)
    print(f"{out}: {len(sc.system.instances)} components, {len(sc.system.connections)} "
          "connections")
    return 0
