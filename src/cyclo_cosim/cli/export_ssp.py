"""``cyclo-cosim export-ssp SCENARIO OUT.ssp``: SystemStructure.ssd + the FMUs, as SSP 1.0.

SSP cannot express the Gauss-Seidel stepping order: when the scenario's result depends on it
(a connection that Jacobi-style tools such as fmpy.ssp and libcosim would delay by one step),
a warning lists those connections."""
import sys


def register(sub):
    from .run import add_scenario_options
    p = sub.add_parser("export-ssp", help="write a scenario as an SSP archive",
                       description=__doc__)
    add_scenario_options(p)
    p.add_argument("output", help="the .ssp file to write")
    p.add_argument("--parameters", choices=["inline", "ssv"], default="inline",
                   help="parameter values inline in the SSD (default) or as resources/INST.ssv")
    p.set_defaults(func=run)


def run(args):
    from ..scenario import ssp
    from .run import load
    sc = load(args)
    out = ssp.export(sc, args.output, parameters=getattr(args, "parameters", "inline"))
    warning = ssp.order_warning(sc)
    if warning:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"{out}: {len(sc.system.instances)} components, {len(sc.system.connections)} "
          "connections")
    return 0
