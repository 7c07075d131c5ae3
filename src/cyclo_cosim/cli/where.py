"""``cyclo-cosim where [PART]``: which project the tool uses, and where its parts are.

Without PART: every part, one per line, and why this project was chosen (explicit =
--project/$CYCLO_COSIM_ROOT, marker = the nearest cyclo-cosim.toml from the current directory
upward, checkout = the source tree the tool runs from, bundled = the default project inside the
installed package). With PART, only that path, for scripts; for example copy a bundled scenario
and point it at the built FMUs:

    sed "s#../../fmus#$(cyclo-cosim where fmus)#" "$(cyclo-cosim where scenarios)/examples/demo_chain.toml" > chain.toml
"""
PARTS = ("root", "models", "scenarios", "fmus", "golden", "cache")


def register(sub):
    p = sub.add_parser("where", help="show the project in use: models, scenarios, FMUs, "
                       "golden references", description=__doc__,
                       formatter_class=__import__("argparse").RawDescriptionHelpFormatter)
    p.add_argument("part", nargs="?", choices=PARTS, help="print only this path")
    p.set_defaults(func=run)


def run(args):
    from .. import paths

    pr = paths.project()
    where = {"root": pr.root, "models": pr.models_dir, "scenarios": pr.scenario_dir,
             "fmus": pr.fmu_dir, "golden": pr.golden_dir, "cache": paths.user_cache()}
    if args.part:
        print(where[args.part])
        return 0
    print(f"project    {pr.root} ({pr.kind})")
    print(f"found by   {pr.reason}")
    for k in PARTS[1:]:
        print(f"{k:10s} {where[k]}")
    return 0
