"""``cyclo-cosim plan SCENARIO``: the stepping schedule and every one-step delay."""


def register(sub):
    from .run import add_scenario_options
    p = sub.add_parser("plan", help="print the schedule and the connections with a delay",
                       description=__doc__)
    add_scenario_options(p)
    p.set_defaults(func=run)


def run(args):
    from .run import load
    sc = load(args)
    plan = sc.resolved.plan
    print(f"scenario: {sc.path}")
    from ..scenario.extends import chain
    files = chain(sc.path)
    if len(files) > 1:  # extends = "...": the files merged, each extending the next
        print("file chain: " + " -> ".join(map(str, files)))
    print(plan.describe())
    conversions = getattr(sc.resolved, "conversions", [])
    print(f"connection conversions ({len(conversions)}):")
    print("\n".join(f"  {c}" for c in conversions) or "  (none)")
    print("initialization order (outputs read, inputs set):")
    print("  " + (", ".join(plan.init_order) or "(no connections)"))
    for w in sc.resolved.warnings:
        print(f"warning: {w}")
    return 0
